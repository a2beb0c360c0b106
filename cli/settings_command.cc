// `mirrorcap settings`: every tracker and detail setting, from the one table each is defined
// in (tracking/tracker_settings.h, details/details_settings.h): name, default, unit, range,
// help. The names are what `track --set`, `ratio --set`, `transfer --set` take and what
// session.json's "settings" and details_summary.json's "settings" record.

#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/tracking/tracker_settings.h"

namespace mirrorcap::cli {

namespace {

void AddSettingsCommand(CLI::App& app, Runner& run) {
  auto which = std::make_shared<std::string>("all");
  CLI::App* cmd = app.add_subcommand("settings", "List the tracker and detail settings (--set name=value)");
  cmd->add_option("which", *which, "tracker, details or all")->capture_default_str();
  cmd->callback([which, &run] {
    run = [which] {
      Require(*which == "all" || *which == "tracker" || *which == "details", "settings",
              "expected tracker, details or all, got '" + which->substr(0, 32) + "'");
      if (*which != "details")
        std::printf("tracker settings (track --set; session.json \"settings\"):\n%s",
                    TrackerSettings().Describe().c_str());
      if (*which == "all") std::printf("\n");
      if (*which != "tracker")
        std::printf("detail settings (ratio/transfer --set; details_summary.json \"settings\"):\n%s",
                    DetailSettings().Describe().c_str());
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(15, AddSettingsCommand);

}  // namespace mirrorcap::cli
