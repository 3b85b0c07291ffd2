// The two helpers every record's ToJson/FromJson in the message library and
// the run store uses: reading a key without throwing, and enum names that
// are parsed once at the boundary.
#ifndef ARO_CORE_PROTOCOL_JSON_FIELDS_H_
#define ARO_CORE_PROTOCOL_JSON_FIELDS_H_

#include <cstddef>
#include <optional>
#include <string_view>

#include <nlohmann/json.hpp>

namespace aro {

// j[key] into *out when present and of a usable type; else *out stays (a
// file from an older or newer aro, or edited by hand, keeps the defaults
// instead of throwing)
template <typename T>
void Get(const nlohmann::json& j, const char* key, T* out) {
  if (!j.is_object()) return;
  auto it = j.find(key);
  if (it == j.end() || it->is_null()) return;
  try {
    *out = it->get<T>();
  } catch (const nlohmann::json::exception&) {
  }
}

// An enum value and its one spelling in files and messages.
template <typename Enum>
struct EnumName {
  Enum value;
  const char* name;
};

template <typename Enum, size_t N>
const char* NameOf(const EnumName<Enum> (&names)[N], Enum value) {
  for (const auto& n : names)
    if (n.value == value) return n.name;
  return "?";
}

template <typename Enum, size_t N>
std::optional<Enum> ParseName(const EnumName<Enum> (&names)[N], std::string_view name) {
  for (const auto& n : names)
    if (name == n.name) return n.value;
  return std::nullopt;
}

}  // namespace aro

#endif  // ARO_CORE_PROTOCOL_JSON_FIELDS_H_
