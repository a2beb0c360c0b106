#pragma once
// Subcommands of the mirrorcap CLI. Each Add*Command registers its options on `app` and sets
// `run` to the function that executes it once parsing succeeded. Runners throw InputError for
// bad input (exit 2); anything else is an internal error (exit 1).

#include <functional>

#include <CLI/CLI.hpp>

namespace mirrorcap::cli {

using Runner = std::function<void()>;

void AddInfoCommand(CLI::App& app, Runner& run);
void AddViewsCommand(CLI::App& app, Runner& run);

}  // namespace mirrorcap::cli
