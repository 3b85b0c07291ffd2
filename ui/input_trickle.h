// Keyboard and mouse button events handed to ImGui 1.86 a frame at a time,
// so that what the events mean survives a slow frame.
//
// ImGui 1.86 (before 1.87's input queue) reads each key as it stands when a
// frame starts and applies every character typed since the last one. Two
// things go wrong when several events arrive between two frames:
// - a key pressed and released in that time was never seen, nor a chord
//   whose modifier let go first (xdotool's ctrl+3: ctrl down, 3 down, ctrl
//   up, 3 up);
// - characters typed just before Ctrl goes down are dropped, because a text
//   field ignores every character of a frame in which Ctrl is held: "abc"
//   then Ctrl+R checks the text without "abc";
// - characters typed just before a click elsewhere are dropped too: the
//   click ends the text field's editing before it takes the frame's typing
//   ("upright" then a click on Set became "uprigh").
// The trickle passes events on in order until one would change the meaning
// of those before it (a key release after a key press, a key or mouse
// button press after typing); that one and all after it wait for the next
// frame. The mouse buttons ImGui polls must agree: while a press is held,
// the frame sees that button up (HoldsMousePress). GLFW-free, so it is
// tested without a window.
#ifndef ARO_UI_INPUT_TRICKLE_H_
#define ARO_UI_INPUT_TRICKLE_H_

#include <deque>
#include <functional>

namespace aro {

struct InputEvent {
  enum class Type { kPress, kRelease, kRepeat, kCharacter, kMousePress, kMouseRelease };
  Type type = Type::kPress;
  int key = 0, scancode = 0, mods = 0;  // a key's (GLFW's values; mods a button's too)
  unsigned int codepoint = 0;           // a character's
  int button = 0;                       // a mouse button's (GLFW's)
};

class InputTrickle {
 public:
  // `deliver` hands one event to ImGui (the backend's callback)
  explicit InputTrickle(std::function<void(const InputEvent&)> deliver)
      : deliver_(std::move(deliver)) {}

  // an event from GLFW: delivered now or held for a later frame
  void Offer(const InputEvent& e) {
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
    std::deque<InputEvent> held;
    held.swap(held_);
    for (const InputEvent& e : held) Offer(e);
  }

  size_t held() const { return held_.size(); }
  // whether a press of this mouse button waits for a later frame
  bool HoldsMousePress(int button) const {
    for (const InputEvent& e : held_)
      if (e.type == InputEvent::Type::kMousePress && e.button == button) return true;
    return false;
  }

 private:
  bool MustWait(const InputEvent& e) const {
    if (e.type == InputEvent::Type::kRelease) return pressed_;
    if (e.type == InputEvent::Type::kPress || e.type == InputEvent::Type::kMousePress)
      return typed_;
    return false;
  }
  void Deliver(const InputEvent& e) {
    if (e.type == InputEvent::Type::kPress) pressed_ = true;
    if (e.type == InputEvent::Type::kCharacter) typed_ = true;
    deliver_(e);
  }

  std::function<void(const InputEvent&)> deliver_;
  bool pressed_ = false;  // a key went down in this frame
  bool typed_ = false;    // a character reached ImGui in this frame
  std::deque<InputEvent> held_;
};

}  // namespace aro

#endif  // ARO_UI_INPUT_TRICKLE_H_
