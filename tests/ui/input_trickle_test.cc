// The keyboard trickle between GLFW and ImGui 1.86: which events reach a
// frame, and in what order.
#include "ui/input_trickle.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace aro {
namespace {

constexpr int kCtrl = 341, kR = 82, kThree = 51, kA = 65;  // GLFW's key codes

KeyboardEvent Press(int key) { return {KeyboardEvent::Type::kPress, key, 0, 0, 0}; }
KeyboardEvent Release(int key) { return {KeyboardEvent::Type::kRelease, key, 0, 0, 0}; }
KeyboardEvent Char(char c) {
  return {KeyboardEvent::Type::kCharacter, 0, 0, 0, static_cast<unsigned>(c)};
}

// what each frame got, as text: "+K" a press, "-K" a release, "c" a character
class Frames {
 public:
  Frames() : trickle_([this](const KeyboardEvent& e) { frames_.back() += Describe(e); }) {}
  // all of `events` arrive before one frame; then frames are drawn until
  // nothing is held
  std::vector<std::string> Run(const std::vector<KeyboardEvent>& events) {
    frames_.assign(1, "");
    for (const KeyboardEvent& e : events) trickle_.Offer(e);
    while (trickle_.held() > 0) {
      frames_.push_back("");
      trickle_.FrameDone();
    }
    trickle_.FrameDone();
    return frames_;
  }

 private:
  static std::string Describe(const KeyboardEvent& e) {
    switch (e.type) {
      case KeyboardEvent::Type::kPress:
        return "+" + std::to_string(e.key) + " ";
      case KeyboardEvent::Type::kRelease:
        return "-" + std::to_string(e.key) + " ";
      case KeyboardEvent::Type::kRepeat:
        return "=" + std::to_string(e.key) + " ";
      case KeyboardEvent::Type::kCharacter:
        return std::string(1, static_cast<char>(e.codepoint)) + " ";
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

// one event per frame, as a person types: nothing is held
TEST(InputTrickle, EventsInTheirOwnFramesPassAtOnce) {
  Frames f;
  EXPECT_EQ(f.Run({Char('a')}), (std::vector<std::string>{"a "}));
  EXPECT_EQ(f.Run({Press(kR)}), (std::vector<std::string>{"+82 "}));
  EXPECT_EQ(f.Run({Release(kR)}), (std::vector<std::string>{"-82 "}));
}

}  // namespace
}  // namespace aro
