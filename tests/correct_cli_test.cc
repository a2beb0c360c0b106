// `mirrorcap correct` and `mirrorcap review` end to end (the contract in docs/corrections.md),
// and a session killed with SIGKILL in the middle of a burst of edits.

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <algorithm>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/session.h"
#include "test_util.h"

namespace mirrorcap {
namespace {

namespace fs = std::filesystem;
using test_util::CliRun;

const fs::path kData = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data";

int Lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

std::map<std::string, std::string> Snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file())
      out[fs::relative(e.path(), dir).string()] = test_util::ReadFile(e.path());
  return out;
}

class CorrectCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(test_util::ScratchDir("correct_cli"));
    const CliRun r = test_util::RunMirrorcap(
        "track --quiet --input " + (kData / "face").string() + " --layout " +
            (kData / "face" / "layout.json").string() + " --rig " +
            (kData / "face" / "rig_truth.json").string() + " --session " +
            (*root_ / "master").string(),
        *root_);
    ASSERT_EQ(r.code, 0) << r.err;
  }
  static void TearDownTestSuite() { delete root_; }

  // A fresh copy of the tracked session for one test.
  fs::path Fresh(const std::string& name) {
    const fs::path dir = *root_ / name;
    fs::remove_all(dir);
    fs::copy(*root_ / "master", dir, fs::copy_options::recursive);
    return dir;
  }
  CliRun Correct(const fs::path& s, const std::string& verb) {
    return test_util::RunMirrorcap("correct --session " + s.string() + " " + verb, *root_);
  }
  // The state a reader sees: files on disk agree with the model's replay.
  static SessionData Check(const fs::path& s) {
    const SessionData d = LoadSession(s);
    EXPECT_FALSE(d.recovered) << "tracks2d.csv not written after the edit";
    EXPECT_FALSE(fs::exists(s / "journal.jsonl")) << "journal not folded in at exit";
    return d;
  }

  static fs::path* root_;
};
fs::path* CorrectCli::root_ = nullptr;

TEST_F(CorrectCli, EveryVerbIsOneUndoStepOnDisk) {
  const fs::path s = Fresh("verbs");
  const SessionData d0 = LoadSession(s);
  const Observation* m07 = d0.tracks.Find(4, "front", "M07");
  ASSERT_NE(m07, nullptr);

  CliRun r = Correct(s, "move --frame 4 --view front --marker M07 --to 300.25,150.5");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("done: move M07"), std::string::npos) << r.out;
  SessionData d = Check(s);
  ASSERT_NE(d.tracks.Find(4, "front", "M07"), nullptr);
  EXPECT_DOUBLE_EQ(d.tracks.Find(4, "front", "M07")->u_px, 300.25);
  EXPECT_EQ(d.tracks.Find(4, "front", "M07")->status, TrackStatus::kManual);
  EXPECT_EQ(d.undo.size(), 1u);

  ASSERT_EQ(Correct(s, "add --frame 5 --view front --marker NEW1 --at 10,20").code, 0);
  d = Check(s);
  EXPECT_NE(std::find(d.labels.begin(), d.labels.end(), "NEW1"), d.labels.end());

  ASSERT_EQ(Correct(s, "delete --frame 5 --view front --marker M07").code, 0);
  EXPECT_EQ(Check(s).tracks.Find(5, "front", "M07"), nullptr);

  std::string left_marker;
  for (const Observation& o : d0.tracks.AtFrame(0))
    if (o.view == "left" && o.marker != "M07") left_marker = o.marker;
  ASSERT_FALSE(left_marker.empty());
  ASSERT_EQ(Correct(s, "delete --frame 0 --view left --marker " + left_marker + " --all-frames").code, 0);
  d = Check(s);
  for (int f = 0; f < 12; ++f) EXPECT_EQ(d.tracks.Find(f, "left", left_marker), nullptr) << f;

  ASSERT_EQ(Correct(s, "relabel --marker NEW1 --to chin").code, 0);
  d = Check(s);
  EXPECT_NE(d.tracks.Find(5, "front", "chin"), nullptr);

  const Observation a = *d.tracks.Find(6, "front", "M10");
  const Observation b = *d.tracks.Find(6, "front", "M11");
  ASSERT_EQ(Correct(s, "swap --view front --markers M10,M11 --frames 6-7").code, 0);
  d = Check(s);
  EXPECT_DOUBLE_EQ(d.tracks.Find(6, "front", "M10")->u_px, b.u_px);
  EXPECT_DOUBLE_EQ(d.tracks.Find(6, "front", "M11")->u_px, a.u_px);

  ASSERT_EQ(Correct(s, "occlude --frame 8 --view front --marker M12").code, 0);
  EXPECT_EQ(Check(s).tracks.Find(8, "front", "M12")->status, TrackStatus::kOccluded);

  ASSERT_EQ(Correct(s, "fill --method linear --max-gap 3 --view front --marker M12").code, 0)
      << r.err;
  EXPECT_EQ(Check(s).tracks.Find(8, "front", "M12")->status, TrackStatus::kInterpolated);

  ASSERT_EQ(Correct(s, "merge --keep M13 --absorb chin").code, 0);
  d = Check(s);
  EXPECT_EQ(std::find(d.labels.begin(), d.labels.end(), "chin"), d.labels.end());

  const size_t steps = d.undo.size();
  EXPECT_EQ(steps, 9u);
  r = Correct(s, "history");
  ASSERT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("9 edits to undo"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("swap"), std::string::npos) << r.out;

  ASSERT_EQ(Correct(s, "undo").code, 0);
  ASSERT_EQ(Correct(s, "undo").code, 0);
  d = Check(s);
  EXPECT_EQ(d.undo.size(), steps - 2);
  EXPECT_EQ(d.redo.size(), 2u);
  EXPECT_EQ(d.tracks.Find(8, "front", "M12")->status, TrackStatus::kOccluded);
  ASSERT_EQ(Correct(s, "redo").code, 0);
  EXPECT_EQ(Check(s).tracks.Find(8, "front", "M12")->status, TrackStatus::kInterpolated);
}

TEST_F(CorrectCli, AcceptKeepsThePositionAndRetrackShowsProgress) {
  const fs::path s = Fresh("accept");
  const SessionData d0 = LoadSession(s);
  const Observation* flagged = nullptr;
  for (const Observation& o : d0.tracks.All())
    if (NeedsReview(o.status) && HasPosition(o.status)) {
      flagged = &*d0.tracks.Find(o.frame, o.view, o.marker);
      break;
    }
  ASSERT_NE(flagged, nullptr) << "the fixture session has no flagged observation";
  const CliRun r = Correct(s, "accept --frame " + std::to_string(flagged->frame) + " --view " +
                                  flagged->view + " --marker " + flagged->marker);
  ASSERT_EQ(r.code, 0) << r.err;
  const SessionData d = Check(s);
  const Observation* now = d.tracks.Find(flagged->frame, flagged->view, flagged->marker);
  EXPECT_EQ(now->status, TrackStatus::kManual);
  EXPECT_DOUBLE_EQ(now->u_px, flagged->u_px);
  EXPECT_DOUBLE_EQ(now->v_px, flagged->v_px);
  EXPECT_EQ(d.undo.back().kind, EditKind::kAccept);

  // Delete a marker's rows at frames 4 and 5, re-track forward from frame 3: the tracker puts
  // them back, as one undo step, with a progress bar on stderr.
  ASSERT_NE(d.tracks.Find(4, "front", "M20"), nullptr);
  ASSERT_EQ(Correct(s, "delete --frame 4 --view front --marker M20").code, 0);
  ASSERT_EQ(Correct(s, "delete --frame 5 --view front --marker M20").code, 0);
  const CliRun t = Correct(s, "retrack --frame 3 --direction forward --to 8 --markers M20");
  ASSERT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.err.find("re-track ["), std::string::npos) << t.err;
  EXPECT_NE(t.out.find("re-track:"), std::string::npos) << t.out;
  const SessionData after = Check(s);
  ASSERT_EQ(after.undo.back().kind, EditKind::kRetrack);
  for (const ObservationChange& c : after.undo.back().changes) {
    EXPECT_EQ(c.marker, "M20");
    EXPECT_GE(c.frame, 4);
    EXPECT_LE(c.frame, 8);
  }
  for (int f : {4, 5}) {
    const Observation* o = after.tracks.Find(f, "front", "M20");
    ASSERT_NE(o, nullptr) << f;
    EXPECT_EQ(o->status, d.tracks.Find(f, "front", "M20")->status) << f;
    EXPECT_NEAR(o->u_px, d.tracks.Find(f, "front", "M20")->u_px, 0.05) << f;
  }
}

TEST_F(CorrectCli, BadMarkerViewOrFrameExitsTwoWithOneLineAndChangesNothing) {
  const fs::path s = Fresh("errors");
  ASSERT_EQ(Correct(s, "move --frame 2 --view front --marker M07 --to 1,2").code, 0);
  const auto before = Snapshot(s);
  struct Case {
    std::string verb, expect;
  };
  const std::vector<Case> cases = {
      {"move --frame 2 --view front --marker NOPE --to 1,2", "NOPE"},
      {"move --frame 2 --view top --marker M07 --to 1,2", "top"},
      {"move --frame 99 --view front --marker M07 --to 1,2", "99"},
      {"move --frame -1 --view front --marker M07 --to 1,2", "-1"},
      {"move --frame 2 --view front --marker M07 --to 1:2", "--to"},
      {"add --frame 2 --view front --marker M07 --at 1,2", "M07"},
      {"delete --frame 2 --view nowhere --marker M07", "nowhere"},
      {"relabel --marker GHOST --to x", "GHOST"},
      {"relabel --marker M07 --to M08", "M08"},
      {"merge --keep M07 --absorb GHOST", "GHOST"},
      {"swap --view front --markers M07,GHOST --frames 1-3", "GHOST"},
      {"swap --view front --markers M07,M08 --frames 1-30", "30"},
      {"swap --view front --markers M07,M08 --frames 5-3", "--frames"},
      {"occlude --frame 200 --view front --marker M07", "200"},
      {"accept --frame 2 --view front --marker GHOST", "GHOST"},
      {"fill --method cubic", "--method"},
      {"fill --marker GHOST", "GHOST"},
      {"retrack --frame 50 --direction forward", "50"},
      {"retrack --frame 2 --direction sideways", "--direction"},
      {"retrack --frame 2 --direction forward --markers GHOST", "GHOST"},
      {"redo", "nothing to redo"},
  };
  for (const Case& c : cases) {
    const CliRun r = Correct(s, c.verb);
    EXPECT_EQ(r.code, 2) << c.verb << ": " << r.err;
    EXPECT_EQ(Lines(r.err), 1) << c.verb << ": " << r.err;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.verb << ": " << r.err;
    EXPECT_EQ(Snapshot(s), before) << c.verb;
  }
  const CliRun missing = test_util::RunMirrorcap(
      "correct --session " + (s.parent_path() / "no_session").string() + " undo", s.parent_path());
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("no_session"), std::string::npos) << missing.err;
}

TEST_F(CorrectCli, ReviewListsEveryFlaggedObservationInFrameOrder) {
  const fs::path s = Fresh("review");
  const SessionData d = LoadSession(s);
  int flagged = 0;
  for (const Observation& o : d.tracks.All()) flagged += NeedsReview(o.status);
  ASSERT_GT(flagged, 0);

  const CliRun r = test_util::RunMirrorcap("review --json --session " + s.string(), s);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_EQ(j["items"].size(), static_cast<size_t>(flagged));
  EXPECT_EQ(j["count"], flagged);
  int last_frame = -1;
  for (const auto& item : j["items"]) {
    EXPECT_GE(item["frame"].get<int>(), last_frame);
    last_frame = item["frame"];
    const Observation* o = d.tracks.Find(item["frame"], item["view"], item["marker"]);
    ASSERT_NE(o, nullptr);
    EXPECT_EQ(item["status"], TrackStatusName(o->status));
    EXPECT_FALSE(item["why"].get<std::string>().empty());
  }
  const CliRun text = test_util::RunMirrorcap("review --session " + s.string(), s);
  ASSERT_EQ(text.code, 0);
  EXPECT_NE(text.out.find(std::to_string(flagged) + " observations need review"), std::string::npos)
      << text.out;
  EXPECT_EQ(Lines(text.out), flagged + 1);

  // Accepting one takes it off the list.
  const auto& first = j["items"][0];
  if (first["u_px"].is_number()) {
    ASSERT_EQ(Correct(s, "accept --frame " + std::to_string(first["frame"].get<int>()) +
                             " --view " + first["view"].get<std::string>() + " --marker " +
                             first["marker"].get<std::string>())
                  .code,
              0);
    const CliRun again = test_util::RunMirrorcap("review --json --session " + s.string(), s);
    EXPECT_EQ(nlohmann::json::parse(again.out)["items"].size(), static_cast<size_t>(flagged - 1));
  }
}

// `review --swaps` lists the winding check's label-swap suspects (the GUI's magenta flags): the
// automatic pass's known error on the fixture (the left mirror's M09 is M12's dot), and both
// labels of a swap made on purpose in the right mirror, on exactly the swapped frames.
TEST_F(CorrectCli, ReviewSwapsListsTheMirrorLabelSwaps) {
  const fs::path s = Fresh("review_swaps");
  auto swaps_of = [&](const std::string& view) {
    const CliRun r = test_util::RunMirrorcap("review --swaps --json --session " + s.string(), s);
    EXPECT_EQ(r.code, 0) << r.err;
    const nlohmann::json j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["swap_count"].get<size_t>(), j["swaps"].size());
    std::map<int, std::vector<std::string>> by_frame;
    for (const auto& w : j["swaps"]) {
      EXPECT_GT(w["triples"].get<int>(), 0);
      EXPECT_GE(w["kept"].get<int>(), 2);
      if (w["view"] == view) by_frame[w["frame"].get<int>()].push_back(w["marker"]);
    }
    return by_frame;
  };
  const auto left = swaps_of("left");
  ASSERT_TRUE(left.count(0));
  EXPECT_NE(std::find(left.at(0).begin(), left.at(0).end(), "M09"), left.at(0).end());
  const auto right_before = swaps_of("right");

  // Two neighbouring markers (in the front view) that the right mirror sees at frames 3..5
  // and that are not suspects there yet.
  const SessionData d = LoadSession(s);
  auto pos = [&](int f, const std::string& view, const std::string& m) {
    const Observation* o = d.tracks.Find(f, view, m);
    return o && HasPosition(o->status) ? std::optional<cv::Point2d>({o->u_px, o->v_px})
                                       : std::nullopt;
  };
  auto suspect_before = [&](int f, const std::string& m) {
    const auto it = right_before.find(f);
    return it != right_before.end() &&
           std::find(it->second.begin(), it->second.end(), m) != it->second.end();
  };
  std::string a, b;
  double best = 1e9;
  for (const std::string& m1 : d.labels)
    for (const std::string& m2 : d.labels) {
      if (m1 >= m2) continue;
      bool ok = true;
      for (int f = 3; f <= 5 && ok; ++f)
        ok = pos(f, "right", m1) && pos(f, "right", m2) && pos(f, "front", m1) &&
             pos(f, "front", m2) && !suspect_before(f, m1) && !suspect_before(f, m2);
      if (!ok) continue;
      const double dist = cv::norm(*pos(4, "front", m1) - *pos(4, "front", m2));
      if (dist < best) best = dist, a = m1, b = m2;
    }
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(Correct(s, "swap --view right --markers " + a + "," + b + " --frames 3-5").code, 0);
  const auto right_after = swaps_of("right");
  for (int f = 3; f <= 5; ++f) {
    ASSERT_TRUE(right_after.count(f)) << "frame " << f;
    const auto& list = right_after.at(f);
    EXPECT_NE(std::find(list.begin(), list.end(), a), list.end()) << a << " at frame " << f;
    EXPECT_NE(std::find(list.begin(), list.end(), b), list.end()) << b << " at frame " << f;
  }
  for (int f : {2, 6})  // outside the swapped frames nothing changed
    EXPECT_EQ(right_after.count(f) ? right_after.at(f) : std::vector<std::string>{},
              right_before.count(f) ? right_before.at(f) : std::vector<std::string>{})
        << "frame " << f;

  // Without --swaps the output is the review list alone (the contract before --swaps).
  const CliRun plain = test_util::RunMirrorcap("review --json --session " + s.string(), s);
  EXPECT_FALSE(nlohmann::json::parse(plain.out).contains("swaps"));
  const CliRun text = test_util::RunMirrorcap("review --swaps --session " + s.string(), s);
  EXPECT_NE(text.out.find("likely label swaps\n"), std::string::npos) << text.out;
}

// A child process makes edits through a journal-mode session and acknowledges each on a
// pipe once the call returned; it is killed with SIGKILL in the middle of the burst. The
// reopened session must hold every acknowledged edit (at most the one in flight is missing).
TEST_F(CorrectCli, KilledDuringABurstOfEditsKeepsEveryAcknowledgedEdit) {
  const fs::path s = Fresh("kill9");
  const SessionData d0 = LoadSession(s);
  std::vector<Observation> targets;
  for (const Observation& o : d0.tracks.All())
    if (o.view == "front" && HasPosition(o.status)) targets.push_back(o);
  ASSERT_GT(targets.size(), 300u);
  auto target_pos = [&](size_t i) { return cv::Point2d(targets[i].u_px + 0.5 + i % 7, 7.25); };

  for (int round = 0; round < 2; ++round) {
    const fs::path dir = Fresh("kill9_" + std::to_string(round));
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t child = ::fork();
    ASSERT_GE(child, 0);
    if (child == 0) {
      ::close(fds[0]);
      try {
        auto session = Session::Open(dir, SessionSaveMode::kJournal);
        for (size_t i = 0; i < targets.size(); ++i) {
          session->model().Move(targets[i].frame, targets[i].view, targets[i].marker,
                                target_pos(i));
          const std::string ack = std::to_string(i) + "\n";
          if (::write(fds[1], ack.data(), ack.size()) < 0) ::_exit(3);
        }
      } catch (...) {
        ::_exit(4);
      }
      ::_exit(0);
    }
    ::close(fds[1]);
    // Kill after a number of acknowledgements (different in each round: the background
    // writer is then at different points).
    const int kill_after = round == 0 ? 40 : 150;
    int acked = -1;
    std::string buf;
    char c;
    while (acked + 1 < kill_after && ::read(fds[0], &c, 1) == 1) {
      if (c == '\n') {
        acked = std::stoi(buf);
        buf.clear();
      } else {
        buf += c;
      }
    }
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
    ::close(fds[0]);
    ASSERT_TRUE(WIFSIGNALED(status)) << "the child finished before it was killed";
    ASSERT_EQ(acked + 1, kill_after);

    // The child may have gone on past the acknowledgements read here: what is kept must be a
    // prefix of the burst that holds every acknowledged edit.
    const SessionData d = LoadSession(dir);
    ASSERT_GE(d.undo.size(), static_cast<size_t>(acked + 1));
    ASSERT_LT(d.undo.size(), targets.size());
    for (size_t i = 0; i < targets.size(); ++i) {
      const Observation* o = d.tracks.Find(targets[i].frame, targets[i].view, targets[i].marker);
      ASSERT_NE(o, nullptr);
      if (i < d.undo.size()) {
        EXPECT_EQ(o->status, TrackStatus::kManual) << "kept edit " << i << " not applied";
        EXPECT_NEAR(o->u_px, target_pos(i).x, 1e-4) << i;
      } else {
        EXPECT_NEAR(o->u_px, targets[i].u_px, 1e-4) << "edit " << i << " was never made";
      }
    }
    // And it opens for editing again, folding the journal in.
    auto session = Session::Open(dir, SessionSaveMode::kJournal);
    EXPECT_EQ(session->model().undo_stack().size(), d.undo.size());
    session->model().Undo();
    session.reset();
    EXPECT_EQ(LoadSession(dir).undo.size(), d.undo.size() - 1);
    EXPECT_FALSE(LoadSession(dir).recovered);
  }
}

}  // namespace
}  // namespace mirrorcap
