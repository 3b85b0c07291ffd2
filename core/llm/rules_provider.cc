#include "core/llm/rules_provider.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <regex>
#include <set>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/llm/prompts.h"
#include "core/llm/reply_parser.h"
#include "core/sim/robot.h"

namespace aro {
namespace {

using nlohmann::json;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return s;
}

// [section] per robot: the registry's defaults (core/sim/robot.h)
// Registry names only: any other name, an alias included, is treated as a
// generic robot.
RulesDefaults RulesFor(const std::string& robot) {
  auto spec = FindRegisteredRobot(robot);
  return spec ? spec->rules : GenericRulesDefaults();
}

// [section] sentence interpretation
// the registered robots' names and their parts ("half cheetah"), so that a
// sentence may name the robot
std::set<std::string> RobotWords() {
  std::set<std::string> words;
  for (const std::string& name : RobotNames()) {
    words.insert(name);
    std::istringstream parts(name);
    for (std::string part; std::getline(parts, part, '_');) words.insert(part);
  }
  return words;
}

const std::set<std::string>& FillerWords() {
  static const std::set<std::string> k = [] {
    std::set<std::string> words = {
        "the", "a", "an", "and", "to", "of", "in", "on", "at", "as", "possible", "without",
        "falling", "fall", "falls", "fallen", "falling", "keep", "keeping", "keeps",
        "maintain", "maintaining", "robot", "please", "its", "it", "your", "yourself",
        "itself", "while", "with",
        "be", "is", "try", "make", "should", "must", "can", "learn", "steady", "stable",
        "stably", "steadily", "much", "very", "not", "don't", "dont", "do", "over", "down",
        "tipping", "body", "same", "spot", "position", "place", "location", "constant",
        "speed", "velocity", "about", "around", "approximately", "roughly", "target",
        "direction", "x", "along", "axis", "positive", "negative", "up", "for", "that",
        "agent", "policy", "possible", "you", "time", "long", "longer", "by", "than",
        "upright", "balance", "balanced", "balancing", "equilibrium", "so", "this", "then",
        "from", "any", "all", "stay", "staying", "remain", "remaining", "continuously"};
    words.merge(RobotWords());
    return words;
  }();
  return k;
}

bool Has(const std::vector<std::string>& words, std::initializer_list<const char*> any) {
  for (const char* w : any)
    if (std::find(words.begin(), words.end(), w) != words.end()) return true;
  return false;
}

std::string Fmt(double v) { return fmt::format("{:g}", v); }

}  // namespace

Result<TaskSpec> InterpretTask(const std::string& sentence, const std::string& robot) {
  std::string text = Lower(sentence);
  TaskSpec spec;
  std::vector<std::string> understood;
  // numbers with units first, so their words do not count as unknown
  std::smatch m;
  static const std::regex speed_re(
      "(\\d+(?:\\.\\d+)?)\\s*(m/s|mps|m\\s*/\\s*s|meters? per second|metres? per second)");
  if (std::regex_search(text, m, speed_re)) {
    spec.target_speed = std::stod(m[1]);
    text = m.prefix().str() + " " + m.suffix().str();
  }
  static const std::regex height_re("(\\d+(?:\\.\\d+)?)\\s*(m|meters?|metres?|cm)\\b");
  if (std::regex_search(text, m, height_re)) {
    double h = std::stod(m[1]);
    if (m[2] == "cm") h /= 100;
    spec.target_height = h;
    text = m.prefix().str() + " " + m.suffix().str();
  }
  static const std::regex phrase_re("as fast as (you can|possible)|as quickly as possible|"
                                    "top speed|full speed|max(imum)? speed");
  bool fast_phrase = std::regex_search(text, phrase_re);
  text = std::regex_replace(text, phrase_re, " fast ");

  std::vector<std::string> words, unknown;
  static const std::regex word_re("[a-z_']+|\\d+(\\.\\d+)?");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), word_re);
       it != std::sregex_iterator(); ++it)
    words.push_back(it->str());

  static const std::set<std::string> kStand = {"stand", "standing", "still", "stationary",
                                               "motionless", "idle"};
  static const std::set<std::string> kForward = {"forward", "forwards", "ahead", "onward",
                                                 "onwards"};
  static const std::set<std::string> kBackward = {"backward", "backwards", "back",
                                                  "reverse", "backwardly"};
  static const std::set<std::string> kMove = {
      "move", "moving", "moves", "walk", "walking", "walks", "run", "running", "runs", "go",
      "going", "hop", "hopping", "hops", "travel", "locomote", "sprint", "sprinting", "jog",
      "jogging", "gallop", "galloping", "advance", "proceed", "head", "race", "dash", "trot"};
  static const std::set<std::string> kFast = {"fast", "faster", "fastest", "quickly", "quick",
                                              "rapidly", "rapid", "sprint", "sprinting",
                                              "dash", "race"};
  static const std::set<std::string> kJump = {"jump", "jumping", "jumps", "leap", "leaping"};
  static const std::set<std::string> kHigh = {"high", "higher", "highest"};
  static const std::set<std::string> kHop = {"hop", "hopping", "hops"};
  static const std::set<std::string> kHeight = {"height", "tall", "elevated", "level",
                                                "meter", "meters", "metres", "torso", "m"};
  bool stand = false, fwd = false, bwd = false, move = false, fast = fast_phrase,
       jump = false, height_word = false, high = false, hop = false;
  for (const std::string& w : words) {
    if (std::isdigit(static_cast<unsigned char>(w[0]))) {
      unknown.push_back(w);
      continue;
    }
    bool known = FillerWords().count(w) > 0;
    if (kStand.count(w)) stand = known = true;
    if (kForward.count(w)) fwd = known = true;
    if (kBackward.count(w)) bwd = known = true;
    if (kMove.count(w)) move = known = true;
    if (kFast.count(w)) fast = known = true;
    if (kJump.count(w)) jump = known = true;
    if (kHeight.count(w)) height_word = known = true;
    if (kHigh.count(w)) high = known = true;
    if (kHop.count(w)) hop = true;
    if (!known) unknown.push_back(w);
  }
  // "hop high" and "jump" are jumping; "hop" alone is a way of moving
  bool is_jump = jump || (high && hop);
  // "hop high" is a jump, not a way of moving
  if (is_jump && hop && !jump) move = false;
  if (spec.target_speed) understood.push_back("a speed of " + Fmt(*spec.target_speed) + " m/s");
  if (spec.target_height) understood.push_back("a height of " + Fmt(*spec.target_height) + " m");
  if (fwd) understood.push_back("forward");
  if (bwd) understood.push_back("backward");
  if (stand) understood.push_back("stand still");
  if (is_jump) understood.push_back("jump");
  if (fast) understood.push_back("as fast as possible");

  auto fail = [&](const std::string& why) -> Result<TaskSpec> {
    return MakeError(fmt::format(
        "the offline rules provider cannot interpret the task \"{}\" for {}: {}. "
        "Understood: {}. It knows: stand still / keep balance; move, walk or run forward "
        "or backward; \"at N m/s\"; \"as fast as possible\"; jump or hop high; \"at a "
        "height of N m\". Rephrase the task, or configure a language model "
        "(--llm openai --base-url URL --model NAME).",
        sentence, robot, why, understood.empty() ? "nothing" : fmt::format("{}", fmt::join(understood, ", "))));
  };
  if (!unknown.empty())
    return fail(fmt::format("it does not know the word{} '{}'", unknown.size() == 1 ? "" : "s",
                            fmt::join(unknown, "', '")));
  if (fwd && bwd) return fail("it asks for both forward and backward");
  bool direction = fwd || bwd;
  if (is_jump && direction) return fail("jumping while moving is not in its library");
  if (stand && direction) return fail("it asks both to stand still and to move");
  if (stand && (fast || spec.target_speed)) return fail("standing still has no speed");
  if (spec.target_height && (direction || move || fast || spec.target_speed))
    return fail("a height target while moving is not in its library");
  if (high && !is_jump) return fail("'high' without jumping or hopping is ambiguous");
  if (height_word && !spec.target_height && !is_jump)
    return fail("it mentions a height but gives no number with a unit (e.g. 1.2 m)");
  if (spec.target_speed && fast) return fail("it gives both a speed and \"as fast as possible\"");
  if (spec.target_speed && *spec.target_speed <= 0) return fail("the speed must be positive");

  if (is_jump) {
    if (fast || spec.target_speed) return fail("a speed for jumping is not in its library");
    spec.skill = Skill::kJump;
    spec.understood = "jump as high as possible";
  } else if (spec.target_height) {
    spec.skill = Skill::kHeight;
    spec.understood = "hold the root at a height of " + Fmt(*spec.target_height) + " m";
  } else if (direction || move || fast || spec.target_speed) {
    spec.skill = bwd ? Skill::kBackward : Skill::kForward;
    spec.understood = std::string("move ") + (bwd ? "backward" : "forward");
    if (!direction) spec.understood += " (no direction given; x is forward)";
    if (spec.target_speed) spec.understood += " at " + Fmt(*spec.target_speed) + " m/s";
    spec.fast = fast;
    if (fast) spec.understood += " as fast as possible";
  } else if (stand || Has(words, {"balance", "balanced", "balancing", "upright", "stay",
                                  "remain", "equilibrium"})) {
    spec.skill = Skill::kStand;
    spec.understood = "stand still and keep balance";
  } else {
    return fail("it names no skill");
  }
  return spec;
}

TaskTargets TargetsFor(const TaskSpec& task, const std::string& robot) {
  const RulesDefaults p = RulesFor(robot);
  TaskTargets t;
  t.must_not_fall = !p.healthy.empty() || !p.not_fallen.empty();
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      if (task.target_speed) {
        t.speed = *task.target_speed;
        t.speed_tolerance = std::max(0.1, 0.2 * t.speed);
      } else if (task.fast) {
        t.speed = p.fast_target;
      } else {
        t.speed = task.skill == Skill::kForward ? p.forward_target : p.backward_target;
      }
      if (p.may_move_flipped) t.must_not_fall = false;
      break;
    case Skill::kStand:
      t.max_drift = 0.5;
      break;
    case Skill::kJump:
      t.height_gain = p.jump_target;
      break;
    case Skill::kHeight:
      t.height = task.target_height.value_or(0);
      t.height_tolerance = 0.1;
      break;
  }
  return t;
}

// The tunable constants (one pattern for suggestions and code, so the two
// cannot disagree on which constants exist) and their values.
namespace {
const std::string kTunableName = "(k[A-Z][A-Za-z0-9]*(?:Weight|Cap))";
const std::string kNumber = "(-?[0-9]*\\.?[0-9]+(?:[eE][-+]?[0-9]+)?)";
}  // namespace

WeightMap WeightChangesFromSuggestions(const std::string& suggestions) {
  WeightMap changes;
  static const std::regex re("\\b" + kTunableName + "\\b[^\\n]*?\\bto\\s+" + kNumber);
  for (auto it = std::sregex_iterator(suggestions.begin(), suggestions.end(), re);
       it != std::sregex_iterator(); ++it)
    changes[(*it)[1]] = std::stod((*it)[2]);
  return changes;
}

WeightMap WeightsInCode(const std::string& code) {
  WeightMap weights;
  static const std::regex re("constexpr\\s+double\\s+" + kTunableName + "\\s*=\\s*" + kNumber);
  for (auto it = std::sregex_iterator(code.begin(), code.end(), re);
       it != std::sregex_iterator(); ++it)
    weights[(*it)[1]] = std::stod((*it)[2]);
  return weights;
}

namespace {

// [section] code composition
struct Term {
  std::string constant;  // e.g. kForwardWeight
  double weight;
  std::string comment;
  std::string name;  // term name in RewardTerms
  std::string expr;  // value before the weight; "W" is replaced by the constant
};

std::string Header(const std::string& what, const TaskSpec& task, const std::string& robot,
                   const std::string& sentence_note) {
  return fmt::format(
      "// {} for {}: {} (written by the offline rules provider)\n{}"
      "#include \"aro_api.h\"\n#include <algorithm>\n#include <cmath>\n\n",
      what, robot, task.understood, sentence_note);
}

std::string PrimaryConstant(const TaskSpec& task) {
  switch (task.skill) {
    case Skill::kForward: return task.target_speed ? "kSpeedWeight" : "kForwardWeight";
    case Skill::kBackward: return task.target_speed ? "kSpeedWeight" : "kBackwardWeight";
    case Skill::kStand: return "kStillWeight";
    case Skill::kJump:
    case Skill::kHeight: return "kHeightWeight";
  }
  return "";
}

}  // namespace

double SpeedCapFloor(double task_speed) { return kMinSpeedCapRatio * task_speed; }

std::string RulesRewardCode(const TaskSpec& task, const std::string& robot,
                            const WeightMap& overrides, int candidate) {
  const RulesDefaults p = RulesFor(robot);
  std::vector<Term> terms;
  const bool alive_bonus = !p.healthy.empty() && p.healthy_weight > 0;
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward: {
      std::string sign = task.skill == Skill::kForward ? "" : "-";
      std::string dir = task.skill == Skill::kForward ? "forward" : "backward";
      if (task.target_speed) {
        terms.push_back({"kSpeedWeight", 1.0, "penalty per m/s of speed error", "speed",
                         fmt::format("-W * std::fabs({}vx - kTargetSpeed)", sign)});
      } else {
        double w = p.forward_weight;
        if (task.fast) w *= 1.5;
        std::string constant = task.skill == Skill::kForward ? "kForwardWeight" : "kBackwardWeight";
        // a robot that can fall gains nothing from sprinting past the task's
        // need: the velocity term saturates at kSpeedCap (not for "as fast as
        // possible", and not for robots that never terminate)
        if (!task.fast && alive_bonus)
          terms.push_back({constant, w, "per m/s of " + dir + " velocity, up to kSpeedCap", dir,
                           "W * std::min(" + sign + "vx, kSpeedCap)"});
        else
          terms.push_back({constant, w, "per m/s of " + dir + " velocity", dir,
                           "W * " + sign + "vx"});
      }
      if (alive_bonus)
        terms.push_back({"kHealthyWeight", p.healthy_weight, "alive bonus per step",
                         "healthy", "W"});
      break;
    }
    case Skill::kStand:
      if (alive_bonus)
        terms.push_back({"kHealthyWeight", p.healthy_weight, "alive bonus per step",
                         "healthy", "W"});
      terms.push_back({"kStillWeight", 1.0,
                       "penalty per m/s of horizontal speed", "still", "-W * std::fabs(vx)"});
      terms.push_back({"kDriftWeight", 0.2, "penalty per m away from the start (capped)",
                       "drift", "-W * std::min(1.0, std::fabs(x))"});
      terms.push_back({"kUprightWeight", alive_bonus ? 0.5 : 1.0,
                       "reward for an upright torso", "upright", "W * upright"});
      break;
    case Skill::kJump:
      if (alive_bonus)
        terms.push_back({"kHealthyWeight", p.healthy_weight, "alive bonus per step",
                         "healthy", "W"});
      terms.push_back({"kHeightWeight", 2.0, "per m of root height above standing",
                       "height", p.stand_height > 0 ? "W * std::max(0.0, z - kStandHeight)"
                                                    : "W * z"});
      terms.push_back({"kUpWeight", 0.5, "per m/s of upward velocity", "up",
                       "W * std::max(0.0, vz)"});
      terms.push_back({"kStillWeight", 0.5, "penalty per m/s of horizontal speed",
                       "still", "-W * std::fabs(vx)"});
      break;
    case Skill::kHeight:
      if (alive_bonus)
        terms.push_back({"kHealthyWeight", p.healthy_weight, "alive bonus per step",
                         "healthy", "W"});
      terms.push_back({"kHeightWeight", 2.0, "1 at the target height, ~0.1 at 0.2 m off",
                       "height", "W * aro::tolerance(z, kTargetHeight, 0.2)"});
      terms.push_back({"kStillWeight", 0.5, "penalty per m/s of horizontal speed",
                       "still", "-W * std::fabs(vx)"});
      break;
  }
  terms.push_back({"kCtrlWeight", p.ctrl_weight, "penalty on the squared action norm",
                   "ctrl", "-W * s.action_squared_norm()"});

  // a deterministic stand-in for sampling several candidates
  static const double kCandidateScale[] = {1.0, 1.5, 0.75, 2.0, 0.5};
  std::string primary = PrimaryConstant(task);
  std::string out = Header("Reward", task, robot,
                           candidate > 0 ? fmt::format("// candidate {}: {} scaled by {:g}\n",
                                                       candidate, primary,
                                                       kCandidateScale[candidate % 5])
                                         : "");
  for (Term& t : terms) {
    auto o = overrides.find(t.constant);
    if (o != overrides.end()) t.weight = o->second;
    if (t.constant == primary && candidate > 0) t.weight *= kCandidateScale[candidate % 5];
    t.weight = std::clamp(t.weight, 0.0, 100.0);
    out += fmt::format("constexpr double {} = {:g};  // {}\n", t.constant, t.weight, t.comment);
  }
  if (task.target_speed) out += fmt::format("constexpr double kTargetSpeed = {:g};  // m/s\n", *task.target_speed);
  for (const Term& t : terms)
    if (t.expr.find("kSpeedCap") != std::string::npos) {
      double target = task.skill == Skill::kForward ? p.forward_target : p.backward_target;
      auto cap = overrides.find("kSpeedCap");
      const bool given = cap != overrides.end();
      const bool floored = given && cap->second < SpeedCapFloor(target);
      out += fmt::format("constexpr double kSpeedCap = {:g};  // m/s, {}\n",
                         !given ? 3.0 * target : floored ? SpeedCapFloor(target) : cap->second,
                         !given    ? "3x the speed the task needs"
                         : floored ? fmt::format("the lowest cap for the task's {:g} m/s "
                                                 "(asked: {:g})", target, cap->second)
                                   : "where the velocity reward stops growing");
      break;
    }
  if (task.skill == Skill::kJump && p.stand_height > 0)
    out += fmt::format("constexpr double kStandHeight = {:g};  // m, root com when standing\n",
                       p.stand_height);
  if (task.target_height)
    out += fmt::format("constexpr double kTargetHeight = {:g};  // m\n", *task.target_height);
  out += "\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n";
  auto uses = [&](const std::string& v) {
    std::regex re("\\b" + v + "\\b");
    for (const Term& t : terms)
      if (std::regex_search(t.expr, re)) return true;
    return false;
  };
  if (uses("vx")) out += fmt::format("  const double vx = ({} - {}) / s.dt();\n", p.x, p.x_before);
  if (uses("x")) out += fmt::format("  const double x = {};\n", p.x);
  if (uses("z")) out += "  const double z = s.root().com().z;\n";
  if (uses("vz"))
    out += "  const double vz = (s.root().com().z - s.root().com_before().z) / s.dt();\n";
  if (uses("upright")) out += fmt::format("  const double upright = {};\n", p.upright);
  if (alive_bonus)
    out += "  // alive bonus as in Gymnasium: the robot's default termination ends the\n"
           "  // episode when it is no longer healthy\n";
  for (const Term& t : terms) {
    std::string expr = std::regex_replace(t.expr, std::regex("\\bW\\b"), t.constant);
    out += fmt::format("  r.add(\"{}\", {});\n", t.name, expr);
  }
  out += "}\n";
  return out;
}

std::string RulesEvaluationCode(const TaskSpec& task, const std::string& robot) {
  const RulesDefaults p = RulesFor(robot);
  TaskTargets t = TargetsFor(task, robot);
  std::string out = Header("Evaluation", task, robot, "");
  out += "constexpr int kEpisodeSteps = 1000;  // a full episode (Gymnasium's limit)\n";
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      out += fmt::format("constexpr double kTargetSpeed = {:g};  // m/s along the task's direction\n", t.speed);
      if (t.speed_tolerance > 0)
        out += fmt::format("constexpr double kSpeedTolerance = {:g};  // m/s\n", t.speed_tolerance);
      break;
    case Skill::kStand:
      out += fmt::format("constexpr double kMaxDrift = {:g};  // m over an episode\n", t.max_drift);
      break;
    case Skill::kJump:
      out += fmt::format("constexpr double kTargetGain = {:g};  // m of root rise\n", t.height_gain);
      break;
    case Skill::kHeight:
      out += fmt::format("constexpr double kTargetHeight = {:g};  // m\n", t.height);
      out += fmt::format("constexpr double kHeightTolerance = {:g};  // m\n", t.height_tolerance);
      break;
  }
  std::string ok = !p.healthy.empty()    ? p.healthy
                   : !p.not_fallen.empty() ? p.not_fallen
                                           : std::string("true");
  out += fmt::format(
      "\nstatic bool Healthy(const aro::StepView& s) {{ return {}; }}\n"
      "static double X(const aro::StepView& s) {{ return {}; }}\n"
      "static double XBefore(const aro::StepView& s) {{ return {}; }}\n\n",
      ok, p.x, p.x_before);
  out += "extern \"C\" void aro_evaluate(const aro::Episode& ep, aro::Metrics& m) {\n"
         "  const int n = ep.length();\n"
         "  if (n <= 0) {\n    m.set(\"task_score\", 0.0);\n    return;\n  }\n"
         "  const double duration = ep.duration() > 0 ? ep.duration() : 1.0;\n"
         "  const double distance = X(ep.last()) - XBefore(ep.step(0));\n"
         "  const double velocity = distance / duration;\n"
         "  int healthy_steps = 0;\n"
         "  double speed_sum = 0, upright_sum = 0;\n";
  if (task.skill == Skill::kJump)
    out += "  double z_max = -1e9;\n  const double z0 = ep.step(0).root().com_before().z;\n";
  if (task.skill == Skill::kHeight) out += "  double height_error_sum = 0;\n";
  out += "  for (int i = 0; i < n; ++i) {\n"
         "    const aro::StepView s = ep.step(i);\n"
         "    if (Healthy(s)) ++healthy_steps;\n"
         "    speed_sum += std::fabs(X(s) - XBefore(s)) / s.dt();\n";
  if (task.skill == Skill::kJump) out += "    z_max = std::max(z_max, s.root().com().z);\n";
  if (task.skill == Skill::kHeight)
    out += "    height_error_sum += std::fabs(s.root().com().z - kTargetHeight);\n";
  out += fmt::format("    upright_sum += {};\n", p.upright);
  out += "  }\n"
         "  // an episode that ends early ended because the robot was unhealthy\n"
         "  const bool fell = !Healthy(ep.last()) || (n < kEpisodeSteps && healthy_steps < n);\n"
         "  const double alive = fell ? aro::clamp01(double(n) / kEpisodeSteps) : 1.0;\n"
         "  m.set(\"x_velocity\", velocity);\n"
         "  m.set(\"distance\", distance);\n"
         "  m.set(\"mean_speed\", speed_sum / n);\n"
         "  m.set(\"fell\", fell ? 1.0 : 0.0);\n"
         "  m.set(\"alive_fraction\", alive);\n"
         "  m.set(\"healthy_fraction\", double(healthy_steps) / n);\n"
         "  m.set(\"upright\", upright_sum / n);\n"
         "  m.set(\"episode_steps\", n);\n";
  std::string alive_factor = t.must_not_fall ? " * alive" : "";
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward: {
      std::string sign = task.skill == Skill::kForward ? "" : "-";
      out += fmt::format("  const double v = {}velocity;  // along the task's direction\n", sign);
      out += fmt::format("  m.set(\"{}_velocity\", v);\n",
                         task.skill == Skill::kForward ? "forward" : "backward");
      if (t.speed_tolerance > 0) {
        out += "  m.set(\"speed_error\", std::fabs(v - kTargetSpeed));\n";
        out += fmt::format("  m.set(\"task_score\", std::exp(-std::fabs(v - kTargetSpeed) / "
                           "(2.0 * kSpeedTolerance)){});\n", alive_factor);
      } else {
        out += fmt::format("  m.set(\"task_score\", aro::clamp01(v / kTargetSpeed){});\n",
                           alive_factor);
      }
      break;
    }
    case Skill::kStand:
      out += "  m.set(\"drift\", std::fabs(distance));\n";
      out += fmt::format("  m.set(\"task_score\", std::exp(-std::fabs(distance) / kMaxDrift){});\n",
                         alive_factor);
      break;
    case Skill::kJump:
      out += "  m.set(\"height_gain\", z_max - z0);\n";
      out += fmt::format("  m.set(\"task_score\", aro::clamp01((z_max - z0) / kTargetGain){});\n",
                         alive_factor);
      break;
    case Skill::kHeight:
      out += "  m.set(\"height_error\", height_error_sum / n);\n";
      out += fmt::format("  m.set(\"task_score\", std::exp(-height_error_sum / n / "
                         "kHeightTolerance){});\n", alive_factor);
      break;
  }
  out += "}\n";
  return out;
}

namespace {

// [section] performance evaluation
struct Metric {
  bool present = false;
  double mean = 0, max = 0;
};

Metric Get(const json& perf, const std::string& name) {
  Metric m;
  const json* metrics = &perf;
  if (perf.contains("metrics") && perf["metrics"].is_object()) metrics = &perf["metrics"];
  if (!metrics->contains(name)) return m;
  const json& v = (*metrics)[name];
  if (v.is_number()) {
    m.present = true;
    m.mean = m.max = v.get<double>();
  } else if (v.is_object() && v.contains("mean") && v["mean"].is_number()) {
    m.present = true;
    m.mean = v["mean"].get<double>();
    m.max = v.contains("max") && v["max"].is_number() ? v["max"].get<double>() : m.mean;
  }
  return m;
}

std::string Change(const WeightMap& weights, const std::string& constant, double fallback,
                   double factor, const std::string& why) {
  auto it = weights.find(constant);
  double from = it != weights.end() ? it->second : fallback;
  double to = std::max(1e-4, from * factor);
  return fmt::format("{} {} from {:.4g} to {:.4g} ({})", factor >= 1 ? "increase" : "decrease",
                     constant, from, to, why);
}

// How much a weight grows when the metric misses by `miss` (its ratio to the
// target): a near miss by half, a far one by up to 4x, so a humanoid that
// drifts five times too far is not tuned over four iterations of an hour.
double StepFor(double miss) { return std::clamp(miss, 1.5, 4.0); }

Result<std::string> RulesVerdict(const TaskSpec& task, const std::string& robot,
                                 const std::string& prompt) {
  auto section = PromptSection(prompt, "PERFORMANCE");
  if (!section)
    return MakeError("the rules provider needs the PERFORMANCE section of the PE prompt "
                     "(----- BEGIN PERFORMANCE ----- ... ----- END PERFORMANCE -----)");
  std::string text = *section;
  auto blocks = FindCodeBlocks(text);
  if (!blocks.empty()) text = blocks[0].code;
  json perf = json::parse(text, nullptr, false);
  if (perf.is_discarded() || !perf.is_object())
    return MakeError("the rules provider cannot read the PERFORMANCE JSON of the PE prompt");
  std::string reward_code;
  std::smatch m;
  // the first ```cpp block after "## Reward code"
  size_t at = prompt.find("## Reward code");
  if (at != std::string::npos) {
    auto code_blocks = FindCodeBlocks(prompt.substr(at));
    if (!code_blocks.empty()) reward_code = code_blocks[0].code;
  }
  WeightMap weights = WeightsInCode(reward_code);
  const RulesDefaults p = RulesFor(robot);
  TaskTargets t = TargetsFor(task, robot);

  std::vector<std::string> findings, suggestions;
  bool satisfied = true;
  Metric fell = Get(perf, "fell"), score = Get(perf, "task_score");
  const bool falling = t.must_not_fall && fell.present && fell.mean > 0;
  // how much the alive bonus grows this iteration (1: not at all)
  double alive_step = 1.0;
  if (falling) {
    satisfied = false;
    findings.push_back(fmt::format("the robot fell in {:.0f}% of the evaluation episodes",
                                   100 * fell.mean));
    if (weights.count("kHealthyWeight")) {
      alive_step = 1.5;
      suggestions.push_back(Change(weights, "kHealthyWeight", p.healthy_weight, alive_step,
                                   "staying healthy must pay more than risky motion"));
    } else if (weights.count("kUprightWeight")) {
      suggestions.push_back(Change(weights, "kUprightWeight", 0.5, 1.5,
                                   "staying upright must pay more"));
    }
    // fast enough but falling: lower the speed at which the reward saturates
    Metric v = Get(perf, task.skill == Skill::kBackward ? "backward_velocity" : "forward_velocity");
    // ... but not below kMinSpeedCapRatio x the task's speed (see SpeedCapFloor)
    if (weights.count("kSpeedCap") && v.present && v.mean >= t.speed) {
      const double cap = weights.at("kSpeedCap");
      const double lower = std::max(cap * 0.7, SpeedCapFloor(t.speed));
      if (lower < cap * 0.999)
        suggestions.push_back(Change(weights, "kSpeedCap", cap, lower / cap,
                                     "a steadier gait at a lower speed still meets the task"));
    }
  }
  bool checked = false;
  std::string primary = PrimaryConstant(task);
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward: {
      const char* name = task.skill == Skill::kForward ? "forward_velocity" : "backward_velocity";
      Metric v = Get(perf, name);
      if (!v.present) {
        Metric x = Get(perf, "x_velocity");
        if (x.present) v = {true, task.skill == Skill::kForward ? x.mean : -x.mean, 0};
      }
      if (!v.present) break;
      checked = true;
      if (t.speed_tolerance > 0) {
        double err = std::fabs(v.mean - t.speed);
        findings.push_back(fmt::format("mean velocity {:.3f} m/s against the target {:g} m/s "
                                       "(tolerance {:g})", v.mean, t.speed, t.speed_tolerance));
        if (err > t.speed_tolerance) {
          satisfied = false;
          suggestions.push_back(Change(weights, "kSpeedWeight", 1.0, 1.5,
                                       "the speed error is too large"));
        }
      } else {
        findings.push_back(fmt::format("mean {} {:.3f} m/s against the target {:g} m/s", name,
                                       v.mean, t.speed));
        if (v.mean < t.speed) satisfied = false;
        // falling comes first: raising the speed weight as well as the alive
        // bonus would only rescale the reward, and a faster gait falls more
        if (v.mean < t.speed && falling) {
          findings.push_back("speed is tuned once the robot stops falling");
        } else if (v.mean < t.speed) {
          suggestions.push_back(Change(weights, primary, p.forward_weight,
                                       StepFor(t.speed / std::max(v.mean, 1e-3)),
                                       "the robot is too slow"));
          if (weights.count("kCtrlWeight") && v.mean < 0.5 * t.speed)
            suggestions.push_back(Change(weights, "kCtrlWeight", p.ctrl_weight, 0.5,
                                         "cheaper actions make faster gaits easier to find"));
        }
      }
      break;
    }
    case Skill::kStand: {
      Metric drift = Get(perf, "drift");
      if (!drift.present) break;
      checked = true;
      findings.push_back(fmt::format("mean drift {:.3f} m against at most {:g} m", drift.mean,
                                     t.max_drift));
      // A larger alive bonus alone dilutes the penalties on motion: a robot that
      // stood still but fell would then stop falling and start drifting. The
      // penalties grow with the bonus so that standing still pays as before.
      if (drift.mean > t.max_drift) {
        satisfied = false;
        const double step = StepFor(drift.mean / t.max_drift) * alive_step;
        suggestions.push_back(Change(weights, "kStillWeight", 1.0, step, "the robot drifts"));
        suggestions.push_back(Change(weights, "kDriftWeight", 0.2, step, "the robot drifts"));
      } else if (alive_step > 1) {
        const char* why = "in proportion to the larger alive bonus";
        suggestions.push_back(Change(weights, "kStillWeight", 1.0, alive_step, why));
        suggestions.push_back(Change(weights, "kDriftWeight", 0.2, alive_step, why));
      }
      break;
    }
    case Skill::kJump: {
      Metric gain = Get(perf, "height_gain");
      if (!gain.present) break;
      checked = true;
      findings.push_back(fmt::format("mean height gain {:.3f} m against the target {:g} m",
                                     gain.mean, t.height_gain));
      if (gain.mean < t.height_gain) {
        satisfied = false;
        suggestions.push_back(Change(weights, "kHeightWeight", 2.0, 1.5, "the jumps are too low"));
        suggestions.push_back(Change(weights, "kUpWeight", 0.5, 1.5, "the jumps are too low"));
      }
      break;
    }
    case Skill::kHeight: {
      Metric err = Get(perf, "height_error");
      if (!err.present) break;
      checked = true;
      findings.push_back(fmt::format("mean height error {:.3f} m against at most {:g} m",
                                     err.mean, t.height_tolerance));
      if (err.mean > t.height_tolerance) {
        satisfied = false;
        suggestions.push_back(Change(weights, "kHeightWeight", 2.0, 1.5,
                                     "the height is off target"));
      }
      break;
    }
  }
  if (!checked) {
    // evaluation code of someone else's: judge by task_score alone
    if (!score.present)
      return MakeError("the PERFORMANCE data has neither the rules metrics nor task_score");
    findings.push_back(fmt::format("task_score {:.3f} (the task's own metrics are absent)",
                                   score.mean));
    if (score.mean < 0.8) {
      satisfied = false;
      if (!primary.empty())
        suggestions.push_back(Change(weights, primary, 1.0, 1.5, "task_score is below 0.8"));
    }
  }
  if (score.present) findings.push_back(fmt::format("task_score {:.3f}", score.mean));
  json verdict = {{"satisfied", satisfied},
                  {"analysis", fmt::format("Task understood as: {}. {}.", task.understood,
                                           fmt::join(findings, "; "))},
                  {"suggestions", satisfied ? std::vector<std::string>{} : suggestions}};
  return "```json\n" + verdict.dump(2) + "\n```\n";
}

}  // namespace

Result<ChatReply> RulesProvider::Chat(const std::vector<ChatMessage>& messages,
                                      const ChatOptions& options) {
  auto t0 = std::chrono::steady_clock::now();
  // the module's own prompt is the first user message (later ones are follow-ups)
  const ChatMessage* prompt = nullptr;
  for (const ChatMessage& m : messages)
    if (m.role == "user") {
      prompt = &m;
      break;
    }
  if (prompt == nullptr) return MakeError("the rules provider got no user message");
  const std::string& text = prompt->text;
  std::string module = Lower(PromptHeader(text, "Module").value_or(options.tag.module));
  std::string reply;
  if (module == "ping") {
    reply = "pong";
  } else {
    auto robot = PromptHeader(text, "Robot");
    auto sentence = PromptHeader(text, "Task");
    if (!robot || !sentence)
      return MakeError("the rules provider needs the \"Robot:\" and \"Task:\" header lines "
                       "of the shipped prompt templates; a custom prompt folder must keep them");
    if (module == "ee") {
      auto description = PromptSection(text, "DESCRIPTION");
      reply = description && *description != "(none)"
                  ? *description
                  : fmt::format("The robot {} (no programmatic description was given).", *robot);
    } else {
      auto task = InterpretTask(*sentence, *robot);
      if (!task.ok()) return MakeError(task.error());
      if (module == "rfg") {
        WeightMap changes = WeightChangesFromSuggestions(PromptSection(text, "SUGGESTIONS").value_or(""));
        // start from the judged reward's constants, so tuning accumulates over
        // iterations instead of falling back to the defaults
        WeightMap weights = WeightsInCode(PromptSection(text, "PREVIOUS REWARD").value_or(""));
        for (const auto& [k, v] : changes) weights[k] = v;
        std::string code = RulesRewardCode(task.value(), *robot, weights, options.tag.candidate);
        std::string applied;
        for (const auto& [k, v] : changes) applied += fmt::format(" {}={:g}", k, v);
        reply = fmt::format("Reward for \"{}\" (understood: {}).{}\n\n```cpp\n{}```\n", *sentence,
                            task->understood,
                            applied.empty() ? "" : " Applied suggestions:" + applied + ".", code);
      } else if (module == "efg") {
        reply = fmt::format("Evaluation for \"{}\" (understood: {}).\n\n```cpp\n{}```\n",
                            *sentence, task->understood,
                            RulesEvaluationCode(task.value(), *robot));
      } else if (module == "pe") {
        auto verdict = RulesVerdict(task.value(), *robot, text);
        if (!verdict.ok()) return MakeError(verdict.error());
        reply = verdict.value();
      } else {
        return MakeError("the rules provider does not know the module '" + module + "'");
      }
    }
  }
  if (options.on_delta) options.on_delta(reply);
  ChatReply out;
  out.text = reply;
  out.model = model();
  out.latency_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace aro
