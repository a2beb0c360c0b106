// mirrorcap: the headless front end over the MirrorCap core. Exit codes: 0 success, 2 bad
// usage or input (one-line cause on stderr), 1 internal error.

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "commands.h"
#include "progress.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::cli {
std::vector<std::pair<int, AddCommandFn>>& CommandRegistry() {
  static std::vector<std::pair<int, AddCommandFn>> registry;
  return registry;
}
}  // namespace mirrorcap::cli

namespace {
// One line, of a length a person reads: inputs quoted in messages may be long or hold newlines.
std::string OneLine(std::string m) {
  for (char& c : m)
    if (c == '\n' || c == '\r') c = ' ';
  constexpr size_t kMax = 1000;
  if (m.size() > kMax) m = m.substr(0, kMax - 3) + "...";
  return m;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"MirrorCap: facial performance capture with a mirror rig"};
  app.set_version_flag("--version", std::string("mirrorcap ") + MIRRORCAP_VERSION);
  app.require_subcommand(1);
  app.fallthrough();  // global flags (-v) may follow the subcommand
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "More log output");

  mirrorcap::cli::Runner run;
  auto& registry = mirrorcap::cli::CommandRegistry();
  std::stable_sort(registry.begin(), registry.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  for (const auto& [order, add] : registry) add(app, run);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    // A usage error is bad input like any other: one line naming the option, exit 2.
    std::fprintf(stderr, "mirrorcap: error: %s (see --help)\n", OneLine(e.what()).c_str());
    return 2;
  }
  spdlog::set_level(verbose ? spdlog::level::debug : spdlog::level::warn);
  try {
    run();
    return 0;
  } catch (const mirrorcap::InputError& e) {
    std::fflush(stdout);
    mirrorcap::cli::EndProgressLine();
    std::fprintf(stderr, "mirrorcap: error: %s\n", OneLine(e.what()).c_str());
    return 2;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    mirrorcap::cli::EndProgressLine();
    std::fprintf(stderr, "mirrorcap: internal error: %s\n", OneLine(e.what()).c_str());
    return 1;
  }
}
