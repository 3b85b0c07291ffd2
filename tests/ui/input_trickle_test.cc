// The keyboard and mouse button trickle between GLFW and ImGui 1.86: which events reach a
// frame, and in what order.
#include "ui/input_trickle.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace aro {
namespace {

constexpr int kCtrl = 341, kR = 82, kThree = 51, kA = 65;  // GLFW's key codes

InputEvent Press(int key) { return {InputEvent::Type::kPress, key, 0, 0, 0}; }
InputEvent Release(int key) { return {InputEvent::Type::kRelease, key, 0, 0, 0}; }
InputEvent Char(char c) {
  return {InputEvent::Type::kCharacter, 0, 0, 0, static_cast<unsigned>(c)};
}
InputEvent Mouse(InputEvent::Type type, int button) { return {type, 0, 0, 0, 0, button}; }

// what each frame got, as text: "+K" a press, "-K" a release, "c" a character
class Frames {
 public:
  Frames() : trickle_([this](const InputEvent& e) { frames_.back() += Describe(e); }) {}
  // all of `events` arrive before one frame; then frames are drawn until
  // nothing is held
  std::vector<std::string> Run(const std::vector<InputEvent>& events) {
    frames_.assign(1, "");
    for (const InputEvent& e : events) trickle_.Offer(e);
    while (trickle_.held() > 0) {
      frames_.push_back("");
      trickle_.FrameDone();
    }
    trickle_.FrameDone();
    return frames_;
  }

 private:
  static std::string Describe(const InputEvent& e) {
    switch (e.type) {
      case InputEvent::Type::kPress:
        return "+" + std::to_string(e.key) + " ";
      case InputEvent::Type::kRelease:
        return "-" + std::to_string(e.key) + " ";
      case InputEvent::Type::kRepeat:
        return "=" + std::to_string(e.key) + " ";
      case InputEvent::Type::kCharacter:
        return std::string(1, static_cast<char>(e.codepoint)) + " ";
      case InputEvent::Type::kMousePress:
        return "+M" + std::to_string(e.button) + " ";
      case InputEvent::Type::kMouseRelease:
        return "-M" + std::to_string(e.button) + " ";
    }
    return "?";
  }
  std::vector<std::string> frames_;
  InputTrickle trickle_;
};

// Text typed just before Ctrl+R in one slow frame: ImGui 1.86 would drop the
// characters (a text field ignores a frame's typing while Ctrl is held), so
// the shortcut waits for the next frame.
TEST(InputTrickle, TypingBeforeAShortcutReachesTheFieldFirst) {
  Frames f;
  EXPECT_EQ(f.Run({Char('x'), Char(';'), Press(kCtrl), Press(kR), Release(kR), Release(kCtrl)}),
            (std::vector<std::string>{"x ; ", "+341 +82 ", "-82 -341 "}));
}

// xdotool's ctrl+3 between two frames: both keys are down in one frame, and
// the releases come after it, so the chord is seen.
TEST(InputTrickle, AChordBetweenTwoFramesIsSeenWhole) {
  Frames f;
  EXPECT_EQ(f.Run({Press(kCtrl), Press(kThree), Release(kCtrl), Release(kThree)}),
            (std::vector<std::string>{"+341 +51 ", "-341 -51 "}));
}

// keys typed fast: each press with its character gets a frame, none is lost
// and the order holds
TEST(InputTrickle, FastTypingKeepsEveryKeyInOrder) {
  Frames f;
  EXPECT_EQ(f.Run({Press(kA), Char('a'), Release(kA), Press(kA + 1), Char('b'), Release(kA + 1)}),
            (std::vector<std::string>{"+65 a ", "-65 +66 b ", "-66 "}));
}

// The end of some typing and a click on a button, all before one slow frame:
// ImGui 1.86's click would end the field's editing before it took the
// characters, so the click waits for the next frame, and while it waits the
// frame must see the button up.
TEST(InputTrickle, AClickAfterTypingWaitsForTheNextFrame) {
  Frames f;
  EXPECT_EQ(f.Run({Char('h'), Char('t'), Mouse(InputEvent::Type::kMousePress, 0),
                   Mouse(InputEvent::Type::kMouseRelease, 0)}),
            (std::vector<std::string>{"h t ", "+M0 -M0 "}));
  InputTrickle trickle([](const InputEvent&) {});
  trickle.Offer(Char('t'));
  trickle.Offer(Mouse(InputEvent::Type::kMousePress, 0));
  EXPECT_TRUE(trickle.HoldsMousePress(0));
  EXPECT_FALSE(trickle.HoldsMousePress(1));
  trickle.FrameDone();
  EXPECT_FALSE(trickle.HoldsMousePress(0));
  // a click of its own passes at once
  EXPECT_EQ(
      f.Run({Mouse(InputEvent::Type::kMousePress, 0), Mouse(InputEvent::Type::kMouseRelease, 0)}),
      (std::vector<std::string>{"+M0 -M0 "}));
}

// one event per frame, as a person types: nothing is held
TEST(InputTrickle, EventsInTheirOwnFramesPassAtOnce) {
  Frames f;
  EXPECT_EQ(f.Run({Char('a')}), (std::vector<std::string>{"a "}));
  EXPECT_EQ(f.Run({Press(kR)}), (std::vector<std::string>{"+82 "}));
  EXPECT_EQ(f.Run({Release(kR)}), (std::vector<std::string>{"-82 "}));
}

}  // namespace
}  // namespace aro
