#include "core/sim/episode.h"

#include <nlohmann/json.hpp>

#include "core/common/fs.h"

namespace aro {

double RecordedEpisode::total_return() const {
  double sum = 0;
  for (double r : reward) sum += r;
  return sum;
}

Status SaveEpisode(const std::string& path, const RecordedEpisode& e) {
  nlohmann::json j;
  j["robot"] = e.robot;
  j["dt"] = e.dt;
  j["nq"] = e.nq;
  j["nv"] = e.nv;
  j["nu"] = e.nu;
  j["length"] = e.length();
  j["terminated"] = e.terminated;
  j["return"] = e.total_return();
  j["qpos"] = e.qpos;
  j["qvel"] = e.qvel;
  j["action"] = e.action;
  j["reward"] = e.reward;
  j["terms"] = e.terms;
  // compact: episodes are large and read by programs
  return WriteFileAtomic(path, j.dump() + "\n");
}

Result<RecordedEpisode> LoadEpisode(const std::string& path) {
  auto j = ReadJson(path);
  if (!j) return MakeError(j.error());
  RecordedEpisode e;
  try {
    e.robot = j->at("robot").get<std::string>();
    e.dt = j->at("dt").get<double>();
    e.nq = j->at("nq").get<int>();
    e.nv = j->at("nv").get<int>();
    e.nu = j->at("nu").get<int>();
    e.terminated = j->value("terminated", false);
    e.qpos = j->at("qpos").get<std::vector<std::vector<double>>>();
    e.qvel = j->at("qvel").get<std::vector<std::vector<double>>>();
    e.action = j->at("action").get<std::vector<std::vector<double>>>();
    e.reward = j->at("reward").get<std::vector<double>>();
    if (j->contains("terms"))
      e.terms = j->at("terms").get<std::map<std::string, std::vector<double>>>();
  } catch (const std::exception& ex) {
    return MakeError("malformed episode file " + path + ": " + ex.what());
  }
  if (e.qpos.size() != e.action.size() + 1 || e.qvel.size() != e.qpos.size())
    return MakeError("malformed episode file " + path + ": state and action counts disagree");
  for (const auto& q : e.qpos)
    if (static_cast<int>(q.size()) != e.nq) return MakeError("malformed episode file " + path + ": qpos size");
  return e;
}

}  // namespace aro
