#include "core/llm/rules_provider.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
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
        "stably", "steadily", "much", "very", "do", "over", "down",
        "tipping", "body", "same", "spot", "position", "place", "location", "constant",
        "speed", "velocity", "about", "around", "approximately", "roughly", "target",
        "direction", "x", "along", "axis", "positive", "up", "for", "that",
        "agent", "policy", "possible", "you", "time", "long", "longer", "by", "than",
        "upright", "balance", "balanced", "balancing", "equilibrium", "so", "this", "then",
        "from", "any", "all", "stay", "staying", "remain", "remaining", "continuously"};
    words.merge(RobotWords());
    return words;
  }();
  return k;
}

// Words that negate what follows them, up to the next clause word: "don't
// fall" is fine, "don't move forward" is refused, never read as its opposite.
const std::set<std::string>& NegationWords() {
  static const std::set<std::string> k = {
      "not", "don't", "dont", "never", "no", "nor", "neither", "without", "avoid",
      "avoiding", "doesn't", "shouldn't", "mustn't", "cannot", "can't", "won't"};
  return k;
}
const std::set<std::string>& ClauseWords() {
  static const std::set<std::string> k = {"and", "but", "or", "while", "then", "so"};
  return k;
}

// Why words it does not know matter, for the error message: each names a
// motion outside its library.
std::string UnknownWordsHint(const std::vector<std::string>& unknown) {
  static const std::set<std::string> kTurning = {
      "turn", "turns", "turning", "rotate", "rotates", "rotating", "spin", "spins",
      "spinning", "left", "right", "sideways", "sideway", "lateral", "laterally", "circle",
      "circles", "yaw", "y"};
  for (const std::string& w : unknown) {
    if (kTurning.count(w))
      return " (it moves only along the x axis: no turning or sideways motion)";
    if (w == "negative") return " (say \"backward\" for the negative x direction)";
  }
  return "";
}

bool Has(const std::vector<std::string>& words, std::initializer_list<const char*> any) {
  for (const char* w : any)
    if (std::find(words.begin(), words.end(), w) != words.end()) return true;
  return false;
}

std::string Fmt(double v) { return fmt::format("{:g}", v); }

// Takes "2 m/s" and "1.2 m" out of the (lowercase) text into spec, so their
// words do not count as unknown. A minus sign stays with its number, so that
// "-1 m/s" is refused rather than read as 1 m/s.
std::string TakeNumbersWithUnits(std::string text, TaskSpec* spec) {
  std::smatch m;
  auto value = [](const std::smatch& m) { return (m[1].matched ? -1 : 1) * std::stod(m[2]); };
  static const std::regex speed_re(
      "(-\\s*)?(\\d+(?:\\.\\d+)?)\\s*(m/s|mps|m\\s*/\\s*s|meters? per second|metres? per second)");
  if (std::regex_search(text, m, speed_re)) {
    spec->target_speed = value(m);
    text = m.prefix().str() + " " + m.suffix().str();
  }
  static const std::regex height_re("(-\\s*)?(\\d+(?:\\.\\d+)?)\\s*(m|meters?|metres?|cm)\\b");
  if (std::regex_search(text, m, height_re)) {
    double h = value(m);
    if (m[3] == "cm") h /= 100;
    spec->target_height = h;
    text = m.prefix().str() + " " + m.suffix().str();
  }
  return text;
}

// what the words of a sentence ask for, before any check
struct SentenceWords {
  std::vector<std::string> words, unknown;
  bool stand = false, fwd = false, bwd = false, move = false, fast = false, jump = false,
       height_word = false, high = false, hop = false;
  bool is_jump = false;
  // a way of moving other than hopping ("walk", "move")
  bool other_move = false;
  bool slow = false, quick = false;  // "slowly", "quickly"
  bool in_place = false;             // "in place", "on the spot", ...
  std::string negated;               // the first negated skill word, e.g. "don't move"
};

// Sorts the words of `text` (units already taken out) into the skill flags;
// words that are neither a skill word nor filler are unknown.
SentenceWords ReadWords(std::string text) {
  SentenceWords s;
  static const std::regex phrase_re("as fast as (you can|possible)|as quickly as possible|"
                                    "top speed|full speed|max(imum)? speed");
  s.fast = std::regex_search(text, phrase_re);
  text = std::regex_replace(text, phrase_re, " fast ");
  static const std::regex place_re(
      "\\b(in|on|at) (the |one |a )?(same )?(place|spot|position|location)\\b");
  s.in_place = std::regex_search(text, place_re);
  text = std::regex_replace(text, place_re, " ");

  static const std::regex word_re("[a-z_']+|\\d+(\\.\\d+)?");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), word_re);
       it != std::sregex_iterator(); ++it)
    s.words.push_back(it->str());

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
  static const std::set<std::string> kFast = {"fast", "faster", "fastest", "rapidly", "rapid",
                                              "sprint", "sprinting", "dash", "race"};
  static const std::set<std::string> kSlow = {"slowly", "slow", "slower"};
  static const std::set<std::string> kQuick = {"quickly", "quick"};
  static const std::set<std::string> kJump = {"jump", "jumping", "jumps", "leap", "leaping"};
  static const std::set<std::string> kHigh = {"high", "higher", "highest"};
  static const std::set<std::string> kHop = {"hop", "hopping", "hops"};
  static const std::set<std::string> kHeight = {"height", "tall", "elevated", "level",
                                                "meter", "meters", "metres", "torso", "m"};
  // stand words that ChooseSkill reads besides kStand
  static const std::set<std::string> kStay = {"balance", "balanced", "balancing", "upright",
                                              "stay", "remain", "equilibrium"};
  std::string negation;  // the negation word in force, if any
  for (const std::string& w : s.words) {
    if (std::isdigit(static_cast<unsigned char>(w[0]))) {
      s.unknown.push_back(w);
      continue;
    }
    bool known = FillerWords().count(w) > 0;
    bool skill = false;
    auto mark = [&](const std::set<std::string>& set, bool* flag) {
      if (!set.count(w)) return;
      *flag = known = skill = true;
    };
    mark(kStand, &s.stand);
    mark(kForward, &s.fwd);
    mark(kBackward, &s.bwd);
    mark(kMove, &s.move);
    mark(kFast, &s.fast);
    mark(kSlow, &s.slow);
    mark(kQuick, &s.quick);
    mark(kJump, &s.jump);
    mark(kHeight, &s.height_word);
    mark(kHigh, &s.high);
    if (kHop.count(w)) s.hop = true;
    if (kMove.count(w) && !kHop.count(w)) s.other_move = true;
    if (kStay.count(w)) skill = true;
    if (ClauseWords().count(w)) negation.clear();
    if (NegationWords().count(w)) {
      negation = w;
      known = true;
    } else if (skill && !negation.empty() && s.negated.empty()) {
      s.negated = negation + " " + w;
    }
    if (!known) s.unknown.push_back(w);
  }
  // "hop high" and "jump" are jumping; "hop" alone is a way of moving
  s.is_jump = s.jump || (s.high && s.hop);
  // "hop high" is a jump, not a way of moving
  if (s.is_jump && s.hop && !s.jump) s.move = false;
  return s;
}

// what the error message lists as understood
std::vector<std::string> UnderstoodParts(const TaskSpec& spec, const SentenceWords& s) {
  std::vector<std::string> understood;
  if (spec.target_speed) understood.push_back("a speed of " + Fmt(*spec.target_speed) + " m/s");
  if (spec.target_height) understood.push_back("a height of " + Fmt(*spec.target_height) + " m");
  if (s.fwd) understood.push_back("forward");
  if (s.bwd) understood.push_back("backward");
  if (s.stand) understood.push_back("stand still");
  if (s.in_place) understood.push_back("in place");
  if (s.hop && !s.is_jump) understood.push_back("hop");
  if (s.is_jump) understood.push_back("jump");
  if (s.fast) understood.push_back("as fast as possible");
  if (s.slow) understood.push_back("slowly");
  if (s.quick) understood.push_back("quickly");
  return understood;
}

// "slowly" or "quickly", for messages
std::string SpeedWord(const SentenceWords& s) { return s.slow ? "slowly" : "quickly"; }

// Why the sentence is outside the rules' library, or nothing when it is not.
std::optional<std::string> Unsupported(const TaskSpec& spec, const SentenceWords& s,
                                       const RulesDefaults& p, const std::string& robot) {
  if (!s.unknown.empty())
    return fmt::format("it does not know the word{} '{}'{}", s.unknown.size() == 1 ? "" : "s",
                       fmt::join(s.unknown, "', '"), UnknownWordsHint(s.unknown));
  if (!s.negated.empty())
    return fmt::format("it does not read negations such as '{}': say what the robot should do "
                       "(e.g. \"stand still\" rather than \"don't move\")",
                       s.negated);
  if (s.fwd && s.bwd) return "it asks for both forward and backward";
  const bool direction = s.fwd || s.bwd;
  const bool speed_word = s.slow || s.quick;
  if (s.is_jump && direction) return "jumping while moving is not in its library";
  if (s.stand && direction) return "it asks both to stand still and to move";
  if (s.stand && s.move && !s.is_jump) return "it asks both to stand still and to move";
  if (s.stand && (s.fast || spec.target_speed || speed_word)) return "standing still has no speed";
  if (s.in_place && direction)
    return fmt::format("it asks both to stay in place and to move {}",
                       s.fwd ? "forward" : "backward");
  if (s.in_place && (s.fast || spec.target_speed || speed_word))
    return "staying in place has no speed";
  if (s.in_place && s.other_move && !s.hop)
    return "moving in place is not in its library (it moves forward or backward, stands, "
           "jumps, or hops in place)";
  if (spec.target_height && (direction || s.move || s.fast || spec.target_speed || speed_word))
    return "a height target while moving is not in its library";
  if (s.high && !s.is_jump) return "'high' without jumping or hopping is ambiguous";
  if (s.height_word && !spec.target_height && !s.is_jump)
    return "it mentions a height but gives no number with a unit (e.g. 1.2 m)";
  if (spec.target_speed && s.fast) return "it gives both a speed and \"as fast as possible\"";
  if (s.slow && s.quick) return "it asks both slowly and quickly";
  if (speed_word && s.fast)
    return fmt::format("it asks both {} and \"as fast as possible\"", SpeedWord(s));
  if (speed_word && spec.target_speed)
    return fmt::format("it gives both a speed and \"{}\"", SpeedWord(s));
  if (spec.target_speed && *spec.target_speed < 0)
    return fmt::format("the speed {} m/s is negative: say \"backward at {} m/s\" for the other "
                       "direction",
                       Fmt(*spec.target_speed), Fmt(-*spec.target_speed));
  if (spec.target_speed && *spec.target_speed <= 0) return "the speed must be positive";
  if (spec.target_height && *spec.target_height <= 0) return "the height must be positive";
  if (s.is_jump && (s.fast || spec.target_speed || speed_word))
    return "a speed for jumping is not in its library";
  if (s.hop && !s.is_jump) {
    const bool motion = direction || s.other_move || s.fast || spec.target_speed || speed_word;
    if (!motion && !s.in_place)
      return "'hop' alone does not say where to: say \"hop in place\" or \"hop forward\"";
    // a robot that moves by hopping hops whenever it moves
    const bool can_hop = p.hop_height > 0 && p.stand_height > 0;
    if (!can_hop && (s.in_place || !p.moves_by_hopping))
      return fmt::format("the robot registry gives {} no hop height (RulesDefaults::hop_height), "
                         "so it cannot tell a hop from standing",
                         robot);
  }
  return std::nullopt;
}

// Sets spec's skill and wording from the (checked) words; false when they
// name no skill.
bool ChooseSkill(const SentenceWords& s, const RulesDefaults& p, const std::string& robot,
                 TaskSpec* spec) {
  const bool direction = s.fwd || s.bwd;
  const bool speed_word = s.slow || s.quick;
  if (s.is_jump) {
    spec->skill = Skill::kJump;
    spec->understood = "jump as high as possible";
  } else if (spec->target_height) {
    spec->skill = Skill::kHeight;
    spec->understood = "hold the root at a height of " + Fmt(*spec->target_height) + " m";
  } else if (s.hop && s.in_place) {
    spec->skill = Skill::kHop;
    spec->understood = "hop in place";
  } else if (direction || s.move || s.fast || spec->target_speed || speed_word) {
    spec->skill = s.bwd ? Skill::kBackward : Skill::kForward;
    const char* dir = s.bwd ? "backward" : "forward";
    spec->hop = s.hop && !p.moves_by_hopping;
    spec->understood = fmt::format("{} {}", spec->hop ? "hop" : "move", dir);
    if (s.hop && p.moves_by_hopping)
      spec->note =
          fmt::format("the {} moves by hopping: hopping {} is its {} gait", robot, dir, dir);
    if (!direction) spec->understood += " (no direction given; x is forward)";
    std::string scaled;
    if (speed_word) {
      const double usual = s.bwd ? p.backward_target : p.forward_target;
      const double factor = s.slow ? kSlowFactor : kQuickFactor;
      spec->target_speed = factor * usual;
      scaled = fmt::format(" ({}: {}x the {} m/s it moves {} by default)", SpeedWord(s),
                           Fmt(factor), Fmt(usual), dir);
    }
    if (spec->target_speed) spec->understood += " at " + Fmt(*spec->target_speed) + " m/s" + scaled;
    spec->fast = s.fast;
    if (s.fast) spec->understood += " as fast as possible";
  } else if (s.stand || s.in_place ||
             Has(s.words, {"balance", "balanced", "balancing", "upright", "stay", "remain",
                           "equilibrium"})) {
    spec->skill = Skill::kStand;
    spec->understood = "stand still and keep balance";
  } else {
    return false;
  }
  return true;
}

// The posture words of a sentence, whatever its skill: "upright" is kept
// (not read as plain "move backward"), and words asking to turn over mark
// being upside down as part of the task.
void ReadPosture(const SentenceWords& s, TaskSpec* spec) {
  spec->inversion_asked =
      Has(s.words, {"flip", "flips", "flipped", "flipping", "upside", "inverted", "roll", "rolls",
                    "rolling", "somersault", "lie", "lying", "belly", "handstand"});
  spec->upright = !spec->inversion_asked && Has(s.words, {"upright", "erect", "tall"});
  if (spec->upright && spec->skill != Skill::kStand)
    spec->understood += ", keeping the torso upright";
}

// Why the chosen targets are beyond the robot (RulesDefaults), or nothing.
std::optional<std::string> Implausible(const TaskSpec& spec, const RulesDefaults& p,
                                       const std::string& robot) {
  if (spec.target_speed && p.max_speed > 0 && *spec.target_speed > p.max_speed)
    return fmt::format(
        "{} m/s is far beyond what the {} can do: the robot registry puts its "
        "ceiling at {} m/s",
        Fmt(*spec.target_speed), robot, Fmt(p.max_speed));
  // a height is held, not jumped to: twice the standing height is out of reach
  if (spec.target_height && p.stand_height > 0 && *spec.target_height > 2 * p.stand_height)
    return fmt::format(
        "a height of {} m is far beyond what the {} can hold: its root stands "
        "at {} m",
        Fmt(*spec.target_height), robot, Fmt(p.stand_height));
  return std::nullopt;
}

}  // namespace

Result<TaskSpec> InterpretTask(const std::string& sentence, const std::string& robot) {
  const RulesDefaults p = RulesFor(robot);
  TaskSpec spec;
  // a typographic apostrophe ("don’t") reads as a plain one
  std::string text = std::regex_replace(Lower(sentence), std::regex("\xE2\x80\x99"), "'");
  const SentenceWords words = ReadWords(TakeNumbersWithUnits(text, &spec));
  auto fail = [&](const std::string& why) -> Result<TaskSpec> {
    std::vector<std::string> understood = UnderstoodParts(spec, words);
    return MakeError(fmt::format(
        "the offline rules provider cannot interpret the task \"{}\" for {}: {}. "
        "Understood: {}. It knows: stand still / keep balance; move, walk or run forward "
        "or backward; \"at N m/s\", slowly, quickly; \"as fast as possible\"; jump or hop "
        "high; hop in place; hop forward; \"at a height of N m\". Rephrase the task, or "
        "configure a language model (--llm openai --base-url URL --model NAME).",
        sentence, robot, why, understood.empty() ? "nothing" : fmt::format("{}", fmt::join(understood, ", "))));
  };
  if (auto why = Unsupported(spec, words, p, robot)) return fail(*why);
  if (!ChooseSkill(words, p, robot, &spec)) return fail("it names no skill");
  if (auto why = Implausible(spec, p, robot)) return fail(*why);
  ReadPosture(words, &spec);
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
    case Skill::kHop:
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
  if (task.skill == Skill::kHop || task.hop) {
    t.hop_rate = kMinHopRate;
    t.hop_height = p.hop_height;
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

namespace {
std::string Trimmed(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t"), e = s.find_last_not_of(" \t");
  return b == std::string::npos ? "" : s.substr(b, e - b + 1);
}
}  // namespace

namespace {
// one row of the HISTORY table (FormatHistory)
struct HistoryLine {
  int iteration = -1;
  double score = -1;
  std::string constants;
  bool best = false;
  bool fresh_start = false;  // its verdict asked for one
};

std::vector<HistoryLine> HistoryLines(const std::string& history) {
  std::vector<HistoryLine> rows;
  std::istringstream in(history);
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::istringstream cols(line);
    for (std::string cell; std::getline(cols, cell, '|');) cells.push_back(cell);
    // "| iteration | best candidate | task_score | verdict | constants |"
    if (cells.size() < 6 || cells[1].find_first_of("0123456789") != 1) continue;
    HistoryLine r;
    r.iteration = std::atoi(cells[1].c_str());
    r.best = cells[1].find("best so far") != std::string::npos;
    r.score = cells[3].find_first_of("0123456789") == std::string::npos ? -1 : std::atof(cells[3].c_str());
    r.constants = cells[5];
    r.fresh_start = cells[4].find("fresh start") != std::string::npos;
    rows.push_back(r);
  }
  return rows;
}
}  // namespace

int IterationsWithoutImprovement(const std::string& history, double score) {
  std::vector<double> scores;
  // after a verdict that asked for a fresh start, the next iteration trained
  // from scratch: the stall counts only the iterations after that one, so a
  // fresh start that did not help is followed by refinements of the best
  // again, not by another fresh start at once
  size_t counted_from = 0;
  for (const HistoryLine& r : HistoryLines(history)) {
    if (r.fresh_start) counted_from = scores.size() + 2;
    scores.push_back(r.score);
  }
  scores.push_back(score);
  double best = -std::numeric_limits<double>::infinity();
  int without = 0;
  for (double s : scores) {
    if (s > best + 1e-9) {
      best = s;
      without = 0;
    } else {
      ++without;
    }
  }
  const int after_fresh = static_cast<int>(scores.size()) - static_cast<int>(counted_from);
  return std::min(without, std::max(0, after_fresh));
}

RegressionView ReadRegression(const std::string& history) {
  const std::vector<HistoryLine> rows = HistoryLines(history);
  RegressionView v;
  auto best = std::find_if(rows.begin(), rows.end(), [](const HistoryLine& r) { return r.best; });
  if (rows.empty() || best == rows.end() || best == rows.end() - 1) return v;
  if (rows.back().score >= best->score - 1e-9) return v;
  v.regressed = true;
  v.best_iteration = best->iteration;
  v.last_iteration = rows.back().iteration;
  // "kA=1.5, kB=2" as the code it came from, for the one constant reader
  std::string code;
  std::istringstream pairs(best->constants);
  for (std::string pair; std::getline(pairs, pair, ',');) {
    const size_t eq = pair.find('=');
    if (eq == std::string::npos) continue;
    code += "constexpr double " + Trimmed(pair.substr(0, eq)) + " = " + Trimmed(pair.substr(eq + 1)) + ";\n";
  }
  v.best_weights = WeightsInCode(code);
  return v;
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
    case Skill::kHop: return "kHopWeight";
  }
  return "";
}

// hop in place, or forward / backward while hopping
bool Hops(const TaskSpec& task) { return task.skill == Skill::kHop || task.hop; }

bool HasAliveBonus(const RulesDefaults& p) { return !p.healthy.empty() && p.healthy_weight > 0; }

Term AliveBonusTerm(const RulesDefaults& p) {
  return {"kHealthyWeight", p.healthy_weight, "alive bonus per step", "healthy", "W"};
}

// pays while the root is up to a hop's height above standing: it cannot stay
// in the air, so the most paying policy leaves the ground again and again
Term HopTerm() {
  return {"kHopWeight", 1.0, "per step at a hop's height (kHopHeight) above standing", "hop",
          "W * std::min(1.0, std::max(0.0, z - kStandHeight) / kHopHeight)"};
}

// stand and hop in place: penalties on speed and on the distance from the start
void AddStayTerms(double still_weight, std::vector<Term>* terms) {
  terms->push_back({"kStillWeight", still_weight, "penalty per m/s of horizontal speed", "still",
                    "-W * std::fabs(vx)"});
  terms->push_back({"kDriftWeight", 0.2, "penalty per m away from the start (capped)", "drift",
                    "-W * std::min(1.0, std::fabs(x))"});
}

// forward or backward: a speed-error or velocity term, then the alive bonus
void AddMotionTerms(const TaskSpec& task, const RulesDefaults& p, std::vector<Term>* terms) {
  const bool alive_bonus = HasAliveBonus(p);
  std::string sign = task.skill == Skill::kForward ? "" : "-";
  std::string dir = task.skill == Skill::kForward ? "forward" : "backward";
  if (task.target_speed) {
    terms->push_back({"kSpeedWeight", 1.0, "penalty per m/s of speed error", "speed",
                      fmt::format("-W * std::fabs({}vx - kTargetSpeed)", sign)});
  } else {
    double w = p.forward_weight;
    if (task.fast) w *= 1.5;
    std::string constant = task.skill == Skill::kForward ? "kForwardWeight" : "kBackwardWeight";
    // a robot that can fall gains nothing from sprinting past the task's
    // need: the velocity term saturates at kSpeedCap (not for "as fast as
    // possible", and not for robots that never terminate)
    if (!task.fast && alive_bonus)
      terms->push_back({constant, w, "per m/s of " + dir + " velocity, up to kSpeedCap", dir,
                        "W * std::min(" + sign + "vx, kSpeedCap)"});
    else
      terms->push_back({constant, w, "per m/s of " + dir + " velocity", dir, "W * " + sign + "vx"});
  }
  if (alive_bonus) terms->push_back(AliveBonusTerm(p));
}

// the reward's terms from the library, in the order the code adds them; a
// moving reward gets the upright term when the task names the posture, the
// constants (a verdict's suggestion, the judged reward) have it, or the
// robot's gaits can turn it over with no termination to end a flipped
// episode (RulesDefaults::may_move_flipped), unless the task asks to turn over
std::vector<Term> TermsFor(const TaskSpec& task, const RulesDefaults& p,
                           const WeightMap& overrides) {
  std::vector<Term> terms;
  const bool alive_bonus = HasAliveBonus(p);
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      AddMotionTerms(task, p, &terms);
      if (task.hop) terms.push_back(HopTerm());
      if (!p.upright.empty() && !task.inversion_asked &&
          (task.upright || overrides.count("kUprightWeight") || p.may_move_flipped))
        terms.push_back(
            {"kUprightWeight", 1.0, "reward for an upright torso", "upright", "W * upright"});
      break;
    case Skill::kHop:
      if (alive_bonus) terms.push_back(AliveBonusTerm(p));
      terms.push_back(HopTerm());
      AddStayTerms(1.0, &terms);
      break;
    case Skill::kStand:
      if (alive_bonus) terms.push_back(AliveBonusTerm(p));
      AddStayTerms(1.0, &terms);
      terms.push_back({"kUprightWeight", alive_bonus ? 0.5 : 1.0,
                       "reward for an upright torso", "upright", "W * upright"});
      break;
    case Skill::kJump:
      if (alive_bonus) terms.push_back(AliveBonusTerm(p));
      terms.push_back({"kHeightWeight", 2.0, "per m of root height above standing",
                       "height", p.stand_height > 0 ? "W * std::max(0.0, z - kStandHeight)"
                                                    : "W * z"});
      terms.push_back({"kUpWeight", 0.5, "per m/s of upward velocity", "up",
                       "W * std::max(0.0, vz)"});
      terms.push_back({"kStillWeight", 0.5, "penalty per m/s of horizontal speed",
                       "still", "-W * std::fabs(vx)"});
      break;
    case Skill::kHeight:
      if (alive_bonus) terms.push_back(AliveBonusTerm(p));
      terms.push_back({"kHeightWeight", 2.0, "1 at the target height, ~0.1 at 0.2 m off",
                       "height", "W * aro::tolerance(z, kTargetHeight, 0.2)"});
      terms.push_back({"kStillWeight", 0.5, "penalty per m/s of horizontal speed",
                       "still", "-W * std::fabs(vx)"});
      break;
  }
  terms.push_back({"kCtrlWeight", p.ctrl_weight, "penalty on the squared action norm",
                   "ctrl", "-W * s.action_squared_norm()"});
  return terms;
}

// a deterministic stand-in for sampling several candidates
double CandidateScale(int candidate) {
  static const double kCandidateScale[] = {1.0, 1.5, 0.75, 2.0, 0.5};
  return kCandidateScale[candidate % 5];
}

// one constant per term: the default or the override, the candidate's scale
// on the primary weight, clamped to [0, 100]
std::string WeightConstants(const std::vector<Term>& terms, const std::string& primary,
                            const WeightMap& overrides, int candidate) {
  std::string out;
  for (const Term& t : terms) {
    double weight = t.weight;
    auto o = overrides.find(t.constant);
    if (o != overrides.end()) weight = o->second;
    if (t.constant == primary && candidate > 0) weight *= CandidateScale(candidate);
    weight = std::clamp(weight, 0.0, 100.0);
    out += fmt::format("constexpr double {} = {:g};  // {}\n", t.constant, weight, t.comment);
  }
  return out;
}

// kSpeedCap: 3x the speed the task needs unless overridden, never below
// SpeedCapFloor
std::string SpeedCapConstant(const TaskSpec& task, const RulesDefaults& p,
                             const WeightMap& overrides) {
  double target = task.skill == Skill::kForward ? p.forward_target : p.backward_target;
  auto cap = overrides.find("kSpeedCap");
  const bool given = cap != overrides.end();
  const bool floored = given && cap->second < SpeedCapFloor(target);
  return fmt::format("constexpr double kSpeedCap = {:g};  // m/s, {}\n",
                     !given    ? 3.0 * target
                     : floored ? SpeedCapFloor(target)
                               : cap->second,
                     !given    ? "3x the speed the task needs"
                     : floored ? fmt::format("the lowest cap for the task's {:g} m/s "
                                             "(asked: {:g})",
                                             target, cap->second)
                               : "where the velocity reward stops growing");
}

std::string StandHeightConstant(const RulesDefaults& p) {
  return fmt::format("constexpr double kStandHeight = {:g};  // m, root com when standing\n",
                     p.stand_height);
}
std::string HopHeightConstant(const RulesDefaults& p) {
  return fmt::format("constexpr double kHopHeight = {:g};  // m of rise above standing: a hop\n",
                     p.hop_height);
}

// the task's constants that the terms refer to
std::string TaskConstants(const std::vector<Term>& terms, const TaskSpec& task,
                          const RulesDefaults& p, const WeightMap& overrides) {
  auto used = [&](const std::string& constant) {
    for (const Term& t : terms)
      if (t.expr.find(constant) != std::string::npos) return true;
    return false;
  };
  std::string out;
  if (task.target_speed) out += fmt::format("constexpr double kTargetSpeed = {:g};  // m/s\n", *task.target_speed);
  if (used("kSpeedCap")) out += SpeedCapConstant(task, p, overrides);
  if (used("kStandHeight")) out += StandHeightConstant(p);
  if (used("kHopHeight")) out += HopHeightConstant(p);
  if (task.target_height)
    out += fmt::format("constexpr double kTargetHeight = {:g};  // m\n", *task.target_height);
  return out;
}

// aro_reward: the quantities the terms use, then one r.add per term
std::string RewardFunctionCode(const std::vector<Term>& terms, const RulesDefaults& p) {
  std::string out =
      "\nextern \"C\" void aro_reward(const aro::StepView& s, aro::RewardTerms& r) {\n";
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
  if (HasAliveBonus(p))
    out += "  // alive bonus as in Gymnasium: the robot's default termination ends the\n"
           "  // episode when it is no longer healthy\n";
  for (const Term& t : terms) {
    std::string expr = std::regex_replace(t.expr, std::regex("\\bW\\b"), t.constant);
    out += fmt::format("  r.add(\"{}\", {});\n", t.name, expr);
  }
  out += "}\n";
  return out;
}

}  // namespace

double SpeedCapFloor(double task_speed) { return kMinSpeedCapRatio * task_speed; }

std::string RulesRewardCode(const TaskSpec& task, const std::string& robot,
                            const WeightMap& overrides, int candidate) {
  const RulesDefaults p = RulesFor(robot);
  const std::vector<Term> terms = TermsFor(task, p, overrides);
  const std::string primary = PrimaryConstant(task);
  std::string out =
      Header("Reward", task, robot,
             candidate > 0 ? fmt::format("// candidate {}: {} scaled by {:g}\n", candidate, primary,
                                         CandidateScale(candidate))
                           : "");
  out += WeightConstants(terms, primary, overrides, candidate);
  out += TaskConstants(terms, task, p, overrides);
  out += RewardFunctionCode(terms, p);
  return out;
}

// The C++ condition under which one episode does the task: the checks the
// rules PE applies to the means, applied to this episode's own values.
std::string SuccessCondition(const TaskSpec& task, const TaskTargets& t) {
  std::string done;
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      done = t.speed_tolerance > 0 ? "std::fabs(v - kTargetSpeed) <= kSpeedTolerance" : "v >= kTargetSpeed";
      break;
    case Skill::kStand:
    case Skill::kHop:
      done = "std::fabs(distance) <= kMaxDrift";
      break;
    case Skill::kJump:
      done = "z_max - z0 >= kTargetGain";
      break;
    case Skill::kHeight:
      done = "height_error_sum / n <= kHeightTolerance";
      break;
  }
  if (Hops(task)) done += " && hops / duration >= kMinHopRate";
  if (t.must_not_fall) done += " && !fell";
  return "(" + done + ")";
}

// The evaluation function's constants: the task's targets in its units.
std::string EvaluationConstants(const TaskSpec& task, const TaskTargets& t, const RulesDefaults& p) {
  std::string out = "constexpr int kEpisodeSteps = 1000;  // a full episode (Gymnasium's limit)\n";
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      out += fmt::format("constexpr double kTargetSpeed = {:g};  // m/s along the task's direction\n", t.speed);
      if (t.speed_tolerance > 0)
        out += fmt::format("constexpr double kSpeedTolerance = {:g};  // m/s\n", t.speed_tolerance);
      break;
    case Skill::kStand:
    case Skill::kHop:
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
  if (Hops(task)) {
    out += StandHeightConstant(p) + HopHeightConstant(p);
    out += fmt::format("constexpr double kMinHopRate = {:g};  // hops per second\n", t.hop_rate);
  }
  return out;
}

// The evaluation function's skill metric and task_score lines.
std::string EvaluationScore(const TaskSpec& task, const TaskTargets& t) {
  std::string out;
  std::string alive_factor = t.must_not_fall ? " * alive" : "";
  // hopping tasks score the hops too (before the alive factor)
  const std::string hop_factor = Hops(task) ? " * aro::clamp01(hops / duration / kMinHopRate)" : "";
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward: {
      std::string sign = task.skill == Skill::kForward ? "" : "-";
      out += fmt::format("  const double v = {}velocity;  // along the task's direction\n", sign);
      out += fmt::format("  m.set(\"{}_velocity\", v);\n",
                         task.skill == Skill::kForward ? "forward" : "backward");
      if (t.speed_tolerance > 0) {
        // how much of the task was done: the share of the target speed
        // reached (a robot at a seventh of it scores a seventh), falling as
        // it overshoots; the tolerance is the success check's
        out += "  m.set(\"speed_error\", std::fabs(v - kTargetSpeed));\n";
        out += fmt::format(
            "  m.set(\"task_score\", aro::clamp01(1.0 - std::fabs(v - kTargetSpeed) / "
            "std::fmax(kTargetSpeed, kSpeedTolerance)){}{});\n",
            hop_factor, alive_factor);
      } else {
        out += fmt::format("  m.set(\"task_score\", aro::clamp01(v / kTargetSpeed){}{});\n",
                           hop_factor, alive_factor);
      }
      break;
    }
    case Skill::kStand:
    case Skill::kHop:
      out += "  m.set(\"drift\", std::fabs(distance));\n";
      out += fmt::format(
          "  m.set(\"task_score\", std::exp(-std::fabs(distance) / kMaxDrift){}{});\n", hop_factor,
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
  return out;
}

std::string RulesEvaluationCode(const TaskSpec& task, const std::string& robot) {
  const RulesDefaults p = RulesFor(robot);
  TaskTargets t = TargetsFor(task, robot);
  std::string out = Header("Evaluation", task, robot, "");
  out += EvaluationConstants(task, t, p);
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
  if (Hops(task))
    out += "  int hops = 0;  // rises of the root to a hop's height\n  bool up = false;\n";
  out += "  for (int i = 0; i < n; ++i) {\n"
         "    const aro::StepView s = ep.step(i);\n"
         "    if (Healthy(s)) ++healthy_steps;\n"
         "    speed_sum += std::fabs(X(s) - XBefore(s)) / s.dt();\n";
  if (task.skill == Skill::kJump) out += "    z_max = std::max(z_max, s.root().com().z);\n";
  if (task.skill == Skill::kHeight)
    out += "    height_error_sum += std::fabs(s.root().com().z - kTargetHeight);\n";
  if (Hops(task))
    out += "    const bool hop_up = s.root().com().z > kStandHeight + kHopHeight;\n"
           "    if (hop_up && !up) ++hops;\n"
           "    up = hop_up;\n";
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
         "  m.set(\"upright\", upright_sum / n);\n";
  if (Hops(task))
    out += "  m.set(\"hops\", hops);\n"
           "  m.set(\"hop_rate\", hops / duration);\n";
  out += EvaluationScore(task, t);
  out += "  // this episode does the task: what the judge checks, per episode\n";
  out += fmt::format("  m.set(\"success\", {} ? 1.0 : 0.0);\n", SuccessCondition(task, t));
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

// the PERFORMANCE JSON of a PE prompt (bare or in a code fence)
// The JSON object of a prompt section: its first code block, or the bare
// section; null when it has none.
json SectionObject(const std::string& section) {
  std::string text = section;
  auto blocks = FindCodeBlocks(text);
  if (!blocks.empty()) text = blocks[0].code;
  json j = json::parse(text, nullptr, false);
  return j.is_object() ? j : json();
}

Result<json> ReadPerformance(const std::string& prompt) {
  auto section = PromptSection(prompt, "PERFORMANCE");
  if (!section)
    return MakeError("the rules provider needs the PERFORMANCE section of the PE prompt "
                     "(----- BEGIN PERFORMANCE ----- ... ----- END PERFORMANCE -----)");
  json perf = SectionObject(*section);
  if (perf.is_null())
    return MakeError("the rules provider cannot read the PERFORMANCE JSON of the PE prompt");
  return perf;
}

// the first ```cpp block after "## Reward code", or nothing
std::string JudgedRewardCode(const std::string& prompt) {
  size_t at = prompt.find("## Reward code");
  if (at == std::string::npos) return "";
  auto code_blocks = FindCodeBlocks(prompt.substr(at));
  return code_blocks.empty() ? "" : code_blocks[0].code;
}

// what PE judges: the metrics, the judged reward's constants and the targets
struct VerdictInputs {
  TaskSpec task;
  json perf;
  WeightMap weights;
  RulesDefaults p;
  TaskTargets t;
};

// the verdict as the checks add to it
struct Judgement {
  bool satisfied = true;
  std::vector<std::string> findings, suggestions;
};

// A robot that falls: pay more for staying healthy (or upright), and lower
// the speed cap if it is fast enough. Returns how much the alive bonus grows
// (1: not at all).
double JudgeFalling(const VerdictInputs& in, double fell, Judgement* j) {
  const WeightMap& weights = in.weights;
  double alive_step = 1.0;
  j->satisfied = false;
  j->findings.push_back(
      fmt::format("the robot fell in {:.0f}% of the evaluation episodes", 100 * fell));
  if (weights.count("kHealthyWeight")) {
    alive_step = 1.5;
    j->suggestions.push_back(Change(weights, "kHealthyWeight", in.p.healthy_weight, alive_step,
                                    "staying healthy must pay more than risky motion"));
  } else if (weights.count("kUprightWeight")) {
    j->suggestions.push_back(
        Change(weights, "kUprightWeight", 0.5, 1.5, "staying upright must pay more"));
  }
  // fast enough but falling: lower the speed at which the reward saturates
  Metric v =
      Get(in.perf, in.task.skill == Skill::kBackward ? "backward_velocity" : "forward_velocity");
  // ... but not below kMinSpeedCapRatio x the task's speed (see SpeedCapFloor)
  if (weights.count("kSpeedCap") && v.present && v.mean >= in.t.speed) {
    const double cap = weights.at("kSpeedCap");
    const double lower = std::max(cap * 0.7, SpeedCapFloor(in.t.speed));
    if (lower < cap * 0.999)
      j->suggestions.push_back(Change(weights, "kSpeedCap", cap, lower / cap,
                                      "a steadier gait at a lower speed still meets the task"));
  }
  return alive_step;
}

// forward or backward: the velocity against the target speed (or its
// tolerance); false when the metrics are absent
bool JudgeSpeed(const VerdictInputs& in, bool falling, Judgement* j) {
  const TaskTargets& t = in.t;
  const bool forward = in.task.skill == Skill::kForward;
  const char* name = forward ? "forward_velocity" : "backward_velocity";
  Metric v = Get(in.perf, name);
  if (!v.present) {
    Metric x = Get(in.perf, "x_velocity");
    if (x.present) v = {true, forward ? x.mean : -x.mean, 0};
  }
  if (!v.present) return false;
  if (t.speed_tolerance > 0) {
    double err = std::fabs(v.mean - t.speed);
    j->findings.push_back(
        fmt::format("mean velocity {:.3f} m/s against the target {:g} m/s "
                    "(tolerance {:g})",
                    v.mean, t.speed, t.speed_tolerance));
    if (err > t.speed_tolerance) {
      j->satisfied = false;
      j->suggestions.push_back(
          Change(in.weights, "kSpeedWeight", 1.0, 1.5, "the speed error is too large"));
    }
    return true;
  }
  j->findings.push_back(
      fmt::format("mean {} {:.3f} m/s against the target {:g} m/s", name, v.mean, t.speed));
  if (v.mean < t.speed) j->satisfied = false;
  // falling comes first: raising the speed weight as well as the alive
  // bonus would only rescale the reward, and a faster gait falls more
  if (v.mean < t.speed && falling) {
    j->findings.push_back("speed is tuned once the robot stops falling");
  } else if (v.mean < t.speed) {
    j->suggestions.push_back(Change(in.weights, PrimaryConstant(in.task), in.p.forward_weight,
                                    StepFor(t.speed / std::max(v.mean, 1e-3)),
                                    "the robot is too slow"));
    if (in.weights.count("kCtrlWeight") && v.mean < 0.5 * t.speed)
      j->suggestions.push_back(Change(in.weights, "kCtrlWeight", in.p.ctrl_weight, 0.5,
                                      "cheaper actions make faster gaits easier to find"));
  }
  return true;
}

// stand: the drift against its limit; false when the metric is absent
bool JudgeStand(const VerdictInputs& in, double alive_step, Judgement* j) {
  Metric drift = Get(in.perf, "drift");
  if (!drift.present) return false;
  j->findings.push_back(
      fmt::format("mean drift {:.3f} m against at most {:g} m", drift.mean, in.t.max_drift));
  // A larger alive bonus alone dilutes the penalties on motion: a robot that
  // stood still but fell would then stop falling and start drifting. The
  // penalties grow with the bonus so that standing still pays as before.
  if (drift.mean > in.t.max_drift) {
    j->satisfied = false;
    const double step = StepFor(drift.mean / in.t.max_drift) * alive_step;
    j->suggestions.push_back(Change(in.weights, "kStillWeight", 1.0, step, "the robot drifts"));
    j->suggestions.push_back(Change(in.weights, "kDriftWeight", 0.2, step, "the robot drifts"));
  } else if (alive_step > 1) {
    const char* why = "in proportion to the larger alive bonus";
    j->suggestions.push_back(Change(in.weights, "kStillWeight", 1.0, alive_step, why));
    j->suggestions.push_back(Change(in.weights, "kDriftWeight", 0.2, alive_step, why));
  }
  return true;
}

// hopping: the hop rate against the target; false when the metric is absent
bool JudgeHops(const VerdictInputs& in, Judgement* j) {
  Metric rate = Get(in.perf, "hop_rate");
  if (!rate.present) return false;
  j->findings.push_back(fmt::format(
      "mean hop rate {:.3f} per s against at least {:g} (a hop: the root {:g} m above standing)",
      rate.mean, in.t.hop_rate, in.t.hop_height));
  if (rate.mean < in.t.hop_rate) {
    j->satisfied = false;
    j->suggestions.push_back(Change(in.weights, "kHopWeight", 1.0,
                                    StepFor(in.t.hop_rate / std::max(rate.mean, 1e-3)),
                                    "the robot hops too rarely"));
  }
  return true;
}

// jump: the height gain against the target; false when the metric is absent
bool JudgeJump(const VerdictInputs& in, Judgement* j) {
  Metric gain = Get(in.perf, "height_gain");
  if (!gain.present) return false;
  j->findings.push_back(fmt::format("mean height gain {:.3f} m against the target {:g} m",
                                    gain.mean, in.t.height_gain));
  if (gain.mean < in.t.height_gain) {
    j->satisfied = false;
    j->suggestions.push_back(
        Change(in.weights, "kHeightWeight", 2.0, 1.5, "the jumps are too low"));
    j->suggestions.push_back(Change(in.weights, "kUpWeight", 0.5, 1.5, "the jumps are too low"));
  }
  return true;
}

// height: the height error against the tolerance; false when the metric is
// absent
bool JudgeHeight(const VerdictInputs& in, Judgement* j) {
  Metric err = Get(in.perf, "height_error");
  if (!err.present) return false;
  j->findings.push_back(fmt::format("mean height error {:.3f} m against at most {:g} m", err.mean,
                                    in.t.height_tolerance));
  if (err.mean > in.t.height_tolerance) {
    j->satisfied = false;
    j->suggestions.push_back(
        Change(in.weights, "kHeightWeight", 2.0, 1.5, "the height is off target"));
  }
  return true;
}

// The physics facts of the PE prompt (PhysicsFactsSection), if it has them.
std::optional<PhysicsFacts> ReadPhysicsFacts(const std::string& prompt) {
  auto section = PromptSection(prompt, "PHYSICS FACTS");
  json j = section ? SectionObject(*section) : json();
  if (j.is_null()) return std::nullopt;
  return PhysicsFacts::FromJson(j);
}

// What no generated code wrote: the posture and falls the simulator shows.
// A task that does not ask to turn over is not done upside down or fallen,
// whatever its metrics say; a task that names "upright" is judged on the tilt.
void JudgePosture(const VerdictInputs& in, const PhysicsFacts& f, Judgement* j) {
  const std::string body = f.root_body.empty() ? "the root body" : f.root_body;
  auto upright_advice = [&](const char* why) {
    if (in.weights.count("kUprightWeight"))
      j->suggestions.push_back(
          Change(in.weights, "kUprightWeight", 0.5,
                 StepFor(std::max(f.upside_down_fraction, f.fallen_fraction()) /
                         PhysicsFacts::kMostUpsideDown),
                 why));
    else
      j->suggestions.push_back(fmt::format(
          "increase kUprightWeight from 0 to 1 (add a term rewarding an upright {}: {})", body,
          why));
  };
  if (!in.task.inversion_asked && f.too_much_upside_down()) {
    j->satisfied = false;
    j->findings.push_back(fmt::format(
        "the physics facts (measured by ARO, not by the evaluation code) show the {} upside down "
        "{:.0f}% of the time; the task does not ask for that",
        body, 100 * f.upside_down_fraction));
    upright_advice("the robot moves upside down");
  }
  if (!in.task.inversion_asked && f.too_often_fallen()) {
    j->satisfied = false;
    j->findings.push_back(
        fmt::format("the physics facts show {} of {} episodes fallen (the {} lying past {:.0f} "
                    "deg or the episode ended unhealthy)",
                    f.fallen_episodes, f.episodes, body, PhysicsFacts::kLyingDeg));
    if (!f.too_much_upside_down()) upright_advice("the robot falls");
  }
  if (in.task.upright) {
    j->findings.push_back(
        fmt::format("the {} is within {:.0f} deg of vertical {:.0f}% of the time "
                    "(mean tilt {:.0f} deg)",
                    body, PhysicsFacts::kUprightDeg, 100 * f.upright_fraction, f.mean_tilt_deg));
    if (f.mean_tilt_deg > PhysicsFacts::kUprightDeg) {
      j->satisfied = false;
      upright_advice("the task asks for an upright posture");
    }
  }
}

// evaluation code of someone else's: judge by task_score alone
Status JudgeByScore(const VerdictInputs& in, const Metric& score, Judgement* j) {
  if (!score.present)
    return MakeError("the PERFORMANCE data has neither the rules metrics nor task_score");
  j->findings.push_back(
      fmt::format("task_score {:.3f} (the task's own metrics are absent)", score.mean));
  if (score.mean < 0.8) {
    j->satisfied = false;
    std::string primary = PrimaryConstant(in.task);
    if (!primary.empty())
      j->suggestions.push_back(Change(in.weights, primary, 1.0, 1.5, "task_score is below 0.8"));
  }
  return Status::Ok();
}

Result<std::string> RulesVerdict(const TaskSpec& task, const std::string& robot,
                                 const std::string& prompt) {
  auto perf = ReadPerformance(prompt);
  if (!perf.ok()) return MakeError(perf.error());
  const VerdictInputs in{task, std::move(perf).value(), WeightsInCode(JudgedRewardCode(prompt)),
                         RulesFor(robot), TargetsFor(task, robot)};

  Judgement j;
  Metric fell = Get(in.perf, "fell"), score = Get(in.perf, "task_score");
  const bool falling = in.t.must_not_fall && fell.present && fell.mean > 0;
  const double alive_step = falling ? JudgeFalling(in, fell.mean, &j) : 1.0;
  bool checked = false;
  switch (task.skill) {
    case Skill::kForward:
    case Skill::kBackward:
      checked = JudgeSpeed(in, falling, &j);
      break;
    case Skill::kStand:
    case Skill::kHop:
      checked = JudgeStand(in, alive_step, &j);
      break;
    case Skill::kJump:
      checked = JudgeJump(in, &j);
      break;
    case Skill::kHeight:
      checked = JudgeHeight(in, &j);
      break;
  }
  if (Hops(task)) checked = JudgeHops(in, &j) && checked;
  if (!checked) {
    Status judged = JudgeByScore(in, score, &j);
    if (!judged.ok()) return MakeError(judged.error());
  }
  if (std::optional<PhysicsFacts> facts = ReadPhysicsFacts(prompt)) JudgePosture(in, *facts, &j);
  if (score.present) j.findings.push_back(fmt::format("task_score {:.3f}", score.mean));
  // a best that two iterations did not raise: the warm start keeps the agent
  // where it is, so the next one trains from scratch
  const int stalled = IterationsWithoutImprovement(PromptSection(prompt, "HISTORY").value_or(""),
                                                   score.present ? score.mean : -1);
  const bool fresh_start = !j.satisfied && stalled >= kFreshStartAfter;
  if (fresh_start)
    j.findings.push_back(
        fmt::format("the best task_score so far has not improved for {} iterations: the next "
                    "trains from scratch",
                    stalled));
  json verdict = {{"satisfied", j.satisfied},
                  {"analysis", fmt::format("Task understood as: {}. {}.", task.understood,
                                           fmt::join(j.findings, "; "))},
                  {"suggestions", j.satisfied ? std::vector<std::string>{} : j.suggestions},
                  {"fresh_start", fresh_start}};
  return "```json\n" + verdict.dump(2) + "\n```\n";
}

}  // namespace

Status RulesProvider::CheckTask(const std::string& robot, const std::string& task) {
  auto spec = InterpretTask(task, robot);
  if (!spec.ok()) return MakeError(spec.error(), ErrorCode::kInvalidInput);
  return Status::Ok();
}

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
  const std::string module_name =
      Lower(PromptHeader(text, "Module").value_or(LlmModuleName(options.tag.module)));
  const std::optional<LlmModule> parsed_module = ParseLlmModule(module_name);
  if (!parsed_module)
    return MakeError("the rules provider does not know the module '" + module_name +
                     "' (it answers ee, rfg, efg, pe and ping)");
  const LlmModule module = *parsed_module;
  std::string reply;
  if (module == LlmModule::kPing) {
    reply = "pong";
  } else {
    auto robot = PromptHeader(text, "Robot");
    auto sentence = PromptHeader(text, "Task");
    if (!robot || !sentence)
      return MakeError("the rules provider needs the \"Robot:\" and \"Task:\" header lines "
                       "of the shipped prompt templates; a custom prompt folder must keep them");
    if (module == LlmModule::kEe) {
      auto description = PromptSection(text, "DESCRIPTION");
      reply = description && *description != "(none)"
                  ? *description
                  : fmt::format("The robot {} (no programmatic description was given).", *robot);
    } else {
      auto task = InterpretTask(*sentence, *robot);
      if (!task.ok()) return MakeError(task.error());
      if (module == LlmModule::kRfg) {
        // after a regression: the best iteration's constants, without the
        // suggestions made about the worse reward; otherwise start from the
        // judged reward's constants, so tuning accumulates over iterations
        // instead of falling back to the defaults
        const RegressionView back = ReadRegression(PromptSection(text, "HISTORY").value_or(""));
        WeightMap changes = back.regressed
                                ? WeightMap()
                                : WeightChangesFromSuggestions(PromptSection(text, "SUGGESTIONS").value_or(""));
        WeightMap weights =
            back.regressed ? back.best_weights : WeightsInCode(PromptSection(text, "PREVIOUS REWARD").value_or(""));
        for (const auto& [k, v] : changes) weights[k] = v;
        std::string code = RulesRewardCode(task.value(), *robot, weights, options.tag.candidate);
        std::string applied;
        for (const auto& [k, v] : changes) applied += fmt::format(" {}={:g}", k, v);
        if (back.regressed)
          applied = fmt::format(" Iteration {} scored below iteration {}: back to iteration {}'s constants.",
                                back.last_iteration, back.best_iteration, back.best_iteration);
        else if (!applied.empty())
          applied = " Applied suggestions:" + applied + ".";
        reply = fmt::format("Reward for \"{}\" (understood: {}).{}\n\n```cpp\n{}```\n", *sentence,
                            task->understood, applied, code);
      } else if (module == LlmModule::kEfg) {
        reply = fmt::format("Evaluation for \"{}\" (understood: {}).\n\n```cpp\n{}```\n",
                            *sentence, task->understood,
                            RulesEvaluationCode(task.value(), *robot));
      } else if (module == LlmModule::kPe) {
        auto verdict = RulesVerdict(task.value(), *robot, text);
        if (!verdict.ok()) return MakeError(verdict.error());
        reply = verdict.value();
      } else {
        return MakeError("the rules provider does not know the module '" + module_name + "'");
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
