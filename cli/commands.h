#pragma once
// Subcommands of the mirrorcap CLI. Each <name>_command.cc registers itself with
// MIRRORCAP_REGISTER_COMMAND(order, AddFn); AddFn adds the subcommand and its options to `app`
// and, from the subcommand's callback, sets `run` to the work to do once parsing succeeded.
// Runners throw InputError for bad input (exit 2); anything else is an internal error (exit 1).
// `order` fixes the order in --help (pipeline order: 10 info, 20 views, 30 calibrate, ...).

#include <functional>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

namespace mirrorcap::cli {

using Runner = std::function<void()>;
using AddCommandFn = void (*)(CLI::App& app, Runner& run);

std::vector<std::pair<int, AddCommandFn>>& CommandRegistry();

struct CommandRegistrar {
  CommandRegistrar(int order, AddCommandFn add) { CommandRegistry().emplace_back(order, add); }
};

}  // namespace mirrorcap::cli

#define MIRRORCAP_REGISTER_COMMAND(order, fn) \
  static const ::mirrorcap::cli::CommandRegistrar fn##_registrar(order, fn)
