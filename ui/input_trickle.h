// Keyboard events handed to ImGui 1.86 a frame at a time, so that what the
// events mean survives a slow frame.
//
// ImGui 1.86 (before 1.87's input queue) reads each key as it stands when a
// frame starts and applies every character typed since the last one. Two
// things go wrong when several events arrive between two frames:
// - a key pressed and released in that time was never seen, nor a chord
//   whose modifier let go first (xdotool's ctrl+3: ctrl down, 3 down, ctrl
//   up, 3 up);
// - characters typed just before Ctrl goes down are dropped, because a text
//   field ignores every character of a frame in which Ctrl is held: "abc"
//   then Ctrl+R checks the text without "abc".
// The trickle passes events on in order until one would change the meaning
// of those before it (a release after a press, a press after typing); that
// one and all after it wait for the next frame. GLFW-free, so it is tested
// without a window.
#ifndef ARO_UI_INPUT_TRICKLE_H_
#define ARO_UI_INPUT_TRICKLE_H_

#include <deque>
#include <functional>

namespace aro {

struct KeyboardEvent {
  enum class Type { kPress, kRelease, kRepeat, kCharacter };
  Type type = Type::kPress;
  int key = 0, scancode = 0, mods = 0;  // a key's (GLFW's values)
  unsigned int codepoint = 0;           // a character's
};

class InputTrickle {
 public:
  // `deliver` hands one event to ImGui (the backend's callback)
  explicit InputTrickle(std::function<void(const KeyboardEvent&)> deliver)
      : deliver_(std::move(deliver)) {}

  // an event from GLFW: delivered now or held for a later frame
  void Offer(const KeyboardEvent& e) {
    if (!held_.empty() || MustWait(e)) {
      held_.push_back(e);
      return;
    }
    Deliver(e);
  }

  // a frame has been drawn: the held events go on, as many as the next frame
  // can take
  void FrameDone() {
    pressed_ = typed_ = false;
    std::deque<KeyboardEvent> held;
    held.swap(held_);
    for (const KeyboardEvent& e : held) Offer(e);
  }

  size_t held() const { return held_.size(); }

 private:
  bool MustWait(const KeyboardEvent& e) const {
    if (e.type == KeyboardEvent::Type::kRelease) return pressed_;
    if (e.type == KeyboardEvent::Type::kPress) return typed_;
    return false;
  }
  void Deliver(const KeyboardEvent& e) {
    if (e.type == KeyboardEvent::Type::kPress) pressed_ = true;
    if (e.type == KeyboardEvent::Type::kCharacter) typed_ = true;
    deliver_(e);
  }

  std::function<void(const KeyboardEvent&)> deliver_;
  bool pressed_ = false;  // a key went down in this frame
  bool typed_ = false;    // a character reached ImGui in this frame
  std::deque<KeyboardEvent> held_;
};

}  // namespace aro

#endif  // ARO_UI_INPUT_TRICKLE_H_
