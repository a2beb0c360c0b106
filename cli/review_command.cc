// `mirrorcap review`: the operator's to-do list: every observation that needs review (frame,
// view, marker, status and why), in frame order (a contract, docs/corrections.md):
//   mirrorcap review --session <dir> [--json] [--swaps]

#include <cstdio>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "mirrorcap/jobs/review.h"
#include "mirrorcap/tracking/session.h"

namespace mirrorcap::cli {

namespace {

void AddReviewCommand(CLI::App& app, Runner& run) {
  struct Options {
    std::string session;
    bool json = false;
    bool swaps = false;
  };
  auto o = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("review", "List the observations that need review");
  cmd->add_option("--session", o->session, "Session folder (from mirrorcap track)")->required();
  cmd->add_flag("--json", o->json, "JSON output (an object with an 'items' array)");
  cmd->add_flag("--swaps", o->swaps,
                "Also list likely left/right label swaps in the mirror views (triangle winding)");
  cmd->callback([o, &run] {
    run = [o] {
      const SessionData s = LoadSession(o->session);
      const std::vector<ReviewItem> items = ReviewList(s.tracks);
      std::vector<SwapSuspectItem> swaps;
      if (o->swaps) swaps = SwapSuspectList(s.tracks, s.layout);
      if (o->json) {
        nlohmann::json list = nlohmann::json::array();
        for (const ReviewItem& r : items) {
          nlohmann::json j{{"frame", r.frame},
                           {"view", r.view},
                           {"marker", r.marker},
                           {"status", TrackStatusName(r.status)},
                           {"why", r.why}};
          j["u_px"] = r.has_position ? nlohmann::json(r.u_px) : nlohmann::json(nullptr);
          j["v_px"] = r.has_position ? nlohmann::json(r.v_px) : nlohmann::json(nullptr);
          list.push_back(std::move(j));
        }
        nlohmann::json out{{"session", s.dir.string()}, {"count", items.size()}, {"items", list}};
        if (o->swaps) {
          nlohmann::json swap_list = nlohmann::json::array();
          for (const SwapSuspectItem& w : swaps)
            swap_list.push_back({{"frame", w.frame},
                                 {"view", w.view},
                                 {"marker", w.marker},
                                 {"kept", w.kept},
                                 {"triples", w.triples}});
          out["swap_count"] = swaps.size();
          out["swaps"] = std::move(swap_list);
        }
        std::printf("%s\n", out.dump(2).c_str());
        return;
      }
      std::printf("%zu observations need review\n", items.size());
      for (const ReviewItem& r : items) {
        std::printf("frame %d  %-6s %-10s %-9s", r.frame, r.view.c_str(), r.marker.c_str(),
                    TrackStatusName(r.status));
        if (r.has_position) std::printf(" at %.2f,%.2f", r.u_px, r.v_px);
        std::printf("  %s\n", r.why.c_str());
      }
      if (!o->swaps) return;
      std::printf("%zu likely label swaps\n", swaps.size());
      for (const SwapSuspectItem& w : swaps)
        std::printf("frame %d  %-6s %-10s swap?     %d of %d triangles keep their winding\n",
                    w.frame, w.view.c_str(), w.marker.c_str(), w.kept, w.triples);
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(46, AddReviewCommand);

}  // namespace mirrorcap::cli
