#include "core/codegen/read_only_guard.h"

#include <mujoco/mjxmacro.h>

#include <algorithm>
#include <cstring>
#include <type_traits>

#include <fmt/format.h>

namespace aro {
namespace {

// the sizes in MuJoCo's X macros name mjModel members
#undef MJ_M
#define MJ_M(n) m->n

template <typename T>
std::string ValueText(const unsigned char* p) {
  if constexpr (std::is_floating_point_v<T>) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return fmt::format("{:.6g}", v);
  } else if constexpr (std::is_integral_v<T>) {
    T v;
    std::memcpy(&v, p, sizeof(T));
    return fmt::format("{}", static_cast<long long>(v));
  } else {
    return "(a " + std::to_string(sizeof(T)) + "-byte record)";
  }
}

// element `index` of an array of T, before (in the copy) and after (live)
template <typename T>
StateWrite Element(const std::string& name, size_t index, const unsigned char* before,
                   const unsigned char* after) {
  return {fmt::format("{}[{}]", name, index), ValueText<T>(before + index * sizeof(T)),
          ValueText<T>(after + index * sizeof(T))};
}

// What decides a value's text in a report.
template <typename T>
constexpr ReadOnlyGuard::Values ValuesOf() {
  if constexpr (std::is_same_v<T, double>) return ReadOnlyGuard::Values::kDoubles;
  if constexpr (std::is_same_v<T, float>) return ReadOnlyGuard::Values::kFloats;
  if constexpr (std::is_same_v<T, int>) return ReadOnlyGuard::Values::kInts;
  return ReadOnlyGuard::Values::kBytes;
}

// Arrays every step recomputes before anything reads them (the constraint
// solver's and the collision's, sized by njmax and nconmax: 3 MB of the
// 3.2 MB buffer), so a write there changes nothing
bool IsScratch(const char* rows, const char* cols) {
  for (const char* size : {rows, cols})
    if (std::strstr(size, "njmax") || std::strstr(size, "nconmax") || std::strcmp(size, "nD") == 0)
      return true;
  return false;
}

// Model arrays no physics reads: textures and skins are drawn, never
// simulated (and the textures are 1.4 MB of a 1.4 MB model buffer)
bool IsDrawnOnly(const char* name) {
  return std::strncmp(name, "tex_", 4) == 0 || std::strncmp(name, "skin_", 5) == 0;
}

StateWrite ModelScalar(const mjModel* m, const unsigned char* copy) {
  mjModel before;
  std::memcpy(&before, copy, sizeof(mjModel));
#define X(type, name)                                                                  \
  if (std::memcmp(&before.opt.name, &m->opt.name, sizeof(type)) != 0)                  \
    return {"mjModel.opt." #name,                                                      \
            ValueText<type>(reinterpret_cast<const unsigned char*>(&before.opt.name)), \
            ValueText<type>(reinterpret_cast<const unsigned char*>(&m->opt.name))};
  MJOPTION_SCALARS
#undef X
#define X(name, n)                                                               \
  for (int i = 0; i < (n); ++i)                                                  \
    if (before.opt.name[i] != m->opt.name[i])                                    \
      return {fmt::format("mjModel.opt." #name "[{}]", i),                       \
              fmt::format("{:.6g}", before.opt.name[i]), fmt::format("{:.6g}", m->opt.name[i])};
  MJOPTION_VECTORS
#undef X
  return {"mjModel's record (its sizes, visual settings, statistics or array pointers)", "?",
          "?"};
}

// what decides whether a model and data have the layout the simulation's
// regions were built for: the model's sizes and the data's buffer
std::vector<int> LayoutSizes(const mjModel* m, const mjData* d) {
  std::vector<int> sizes;
#define X(name) sizes.push_back(m->name);
  MJMODEL_INTS
#undef X
  sizes.push_back(d != nullptr ? d->nbuffer : -1);
  return sizes;
}

// the same comparison without building the list (it runs before every call)
bool SameLayout(const mjModel* m, const mjData* d, const std::vector<int>& sizes) {
  size_t i = 0;
#define X(name) \
  if (i >= sizes.size() || sizes[i++] != m->name) return false;
  MJMODEL_INTS
#undef X
  return i + 1 == sizes.size() && sizes[i] == (d != nullptr ? d->nbuffer : -1);
}

}  // namespace

std::string DescribeStateWrite(const StateWrite& w, const std::string& file,
                               const std::string& entry, int step) {
  std::string s = fmt::format("{} wrote {} ({} -> {}) in {}", file, w.where, w.before, w.after,
                              entry);
  if (step >= 0) s += fmt::format(" at step {}", step);
  return s +
         ". Generated code may only read the simulation: the write was undone and the "
         "candidate failed, because a value it writes is motion or a score no physics made. "
         "Compute with local variables (double x = s.qpos(0);) and never write through "
         "raw(), const_cast or the mj_model / mj_data pointers";
}


void ReadOnlyGuard::Watched::Add(const Region& r) {
  if (r.bytes == 0 || r.begin == nullptr) return;
  regions.push_back(r);
  // a gap of alignment padding joins two spans (no other writer touches it)
  if (!spans.empty()) {
    auto& [begin, bytes] = spans.back();
    if (r.begin >= begin + bytes && r.begin <= begin + bytes + 64) {
      bytes = static_cast<size_t>(r.begin + r.bytes - begin);
      return;
    }
  }
  spans.push_back({r.begin, r.bytes});
}

size_t ReadOnlyGuard::Watched::bytes() const {
  size_t total = 0;
  for (const auto& span : spans) total += span.second;
  return total;
}

void ReadOnlyGuard::AddData(const mjModel* m, const mjData* d, Watched* out) {
#define X(type, name, nr, nc)                                                               \
  if (!IsScratch(#nr, #nc))                                                                 \
    out->Add({Kind::kPlain, "mjData." #name, reinterpret_cast<const unsigned char*>(d->name), \
              sizeof(type) * static_cast<size_t>(m->nr) * (nc), ValuesOf<type>(), m});
  MJDATA_POINTERS
#undef X
#define X(type, name)                                                                        \
  out->Add({Kind::kScalar, "mjData." #name, reinterpret_cast<const unsigned char*>(&d->name), \
            sizeof(type), ValuesOf<type>(), m});
  MJDATA_SCALAR
#undef X
}

void ReadOnlyGuard::AddModel(const mjModel* m, Watched* out) {
#define X(type, name, nr, nc)                                                                \
  if (!IsDrawnOnly(#name))                                                                   \
    out->Add({Kind::kPlain, "mjModel." #name, reinterpret_cast<const unsigned char*>(m->name), \
              sizeof(type) * static_cast<size_t>(m->nr) * (nc), ValuesOf<type>(), m});
  MJMODEL_POINTERS
#undef X
  out->Add({Kind::kModelStruct, "mjModel", reinterpret_cast<const unsigned char*>(m),
            sizeof(mjModel), Values::kBytes, m});
}

void ReadOnlyGuard::Clear() { other_.Clear(); }

void ReadOnlyGuard::WatchModel(const mjModel* m) { AddModel(m, &other_); }

void ReadOnlyGuard::WatchRegion(const char* name, const void* begin, size_t bytes, Values values) {
  other_.Add({Kind::kPlain, name, static_cast<const unsigned char*>(begin), bytes, values, nullptr});
}

void ReadOnlyGuard::WatchStep(const StepData& sd) {
  const auto* m = static_cast<const mjModel*>(sd.mj_model);
  const auto* d = static_cast<const mjData*>(sd.mj_data);
  if (m == nullptr) {
    simulation_.Clear();
    simulation_model_ = nullptr;
  } else if (m != simulation_model_ || d != simulation_data_ ||
             !SameLayout(m, d, simulation_sizes_)) {
    simulation_.Clear();
    if (d != nullptr) AddData(m, d, &simulation_);
    AddModel(m, &simulation_);
    simulation_model_ = m;
    simulation_data_ = d;
    simulation_sizes_ = LayoutSizes(m, d);
  }
  // live steps point qpos and friends into mjData (watched above); these
  // are the host's own copies
  auto doubles = [&](const char* name, const double* p, int n) {
    WatchRegion(name, p, sizeof(double) * std::max(n, 0), Values::kDoubles);
  };
  doubles("the step's qpos_before", sd.qpos_prev, sd.nq);
  doubles("the step's qvel_before", sd.qvel_prev, sd.nv);
  doubles("the step's xipos_before", sd.xipos_prev, 3 * sd.nbody);
  doubles("the step's action", sd.action, sd.nu);
  doubles("the step's ctrl_low", sd.ctrl_low, sd.nu);
  doubles("the step's ctrl_high", sd.ctrl_high, sd.nu);
  WatchRegion("the step's contact list", sd.contact_geoms,
              sizeof(int) * 2 * static_cast<size_t>(std::max(sd.ncontact, 0)), Values::kInts);
  if (d == nullptr) {
    // a replayed step owns its state arrays
    doubles("the step's qpos", sd.qpos, sd.nq);
    doubles("the step's qvel", sd.qvel, sd.nv);
  }
  WatchRegion("the step's record (aro::StepData)", &sd, sizeof(StepData), Values::kBytes);
}

void ReadOnlyGuard::Snapshot() {
  const size_t total = simulation_.bytes() + other_.bytes();
  if (copy_.size() < total) copy_.resize(total);
  unsigned char* out = copy_.data();
  for (const Watched* w : {&simulation_, &other_})
    for (const auto& [begin, bytes] : w->spans) {
      std::memcpy(out, begin, bytes);
      out += bytes;
    }
}

std::optional<StateWrite> ReadOnlyGuard::RestoreIfWritten() {
  std::optional<StateWrite> first;
  const unsigned char* copy = copy_.data();
  for (const Watched* w : {&simulation_, &other_})
    for (const auto& [begin, bytes] : w->spans) {
      if (!first && std::memcmp(copy, begin, bytes) != 0) {
        size_t offset = 0;
        while (copy[offset] == begin[offset]) ++offset;
        first = Describe(begin + offset, copy + offset);
      }
      copy += bytes;
    }
  if (!first) return first;
  // undo every write, so that physics goes on from what it computed
  copy = copy_.data();
  for (const Watched* w : {&simulation_, &other_})
    for (const auto& [begin, bytes] : w->spans) {
      std::memcpy(const_cast<unsigned char*>(begin), copy, bytes);
      copy += bytes;
    }
  return first;
}

StateWrite ReadOnlyGuard::Describe(const unsigned char* address, const unsigned char* copy_of) const {
  const Region* region = nullptr;
  for (const Watched* w : {&simulation_, &other_})
    for (const Region& r : w->regions)
      if (address >= r.begin && address < r.begin + r.bytes) region = &r;
  if (region == nullptr) return {"alignment padding between MuJoCo's arrays", "?", "?"};
  const Region& r = *region;
  const size_t offset = static_cast<size_t>(address - r.begin);
  // the copy of the region's first byte
  const unsigned char* copy = copy_of - offset;
  if (r.kind == Kind::kModelStruct) return ModelScalar(r.model, copy);
  auto element = [&](auto zero) {
    using T = decltype(zero);
    if (r.kind == Kind::kScalar) return StateWrite{r.name, ValueText<T>(copy), ValueText<T>(r.begin)};
    return Element<T>(r.name, offset / sizeof(T), copy, r.begin);
  };
  switch (r.values) {
    case Values::kDoubles:
      return element(0.0);
    case Values::kFloats:
      return element(0.0f);
    case Values::kInts:
      return element(0);
    case Values::kBytes:
      break;
  }
  return {fmt::format("{} at byte {}", r.name, offset), ValueText<unsigned char>(copy + offset),
          ValueText<unsigned char>(r.begin + offset)};
}

}  // namespace aro
