// Overloaded{lambdas...}: one visitor from several lambdas, for std::visit
// over the message variants (the C++17 idiom; C++20 has no library type).
#ifndef ARO_CORE_COMMON_OVERLOADED_H_
#define ARO_CORE_COMMON_OVERLOADED_H_

namespace aro {

template <typename... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <typename... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

}  // namespace aro

#endif  // ARO_CORE_COMMON_OVERLOADED_H_
