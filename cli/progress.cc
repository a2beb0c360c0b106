#include "progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <string>

namespace mirrorcap::cli {

namespace {

bool g_line_open = false;  // a terminal bar without its newline yet

struct StageState {
  std::string stage;
  int index = -1;
  int last_decile = -1;
};

}  // namespace

void EndProgressLine() {
  if (g_line_open) std::fputc('\n', stderr);
  g_line_open = false;
}

void AttachProgress(JobContext& context, bool quiet) {
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  auto state = std::make_shared<StageState>();
  if (!quiet) {
    context.OnProgress([tty, state](const JobProgress& p) {
      if (p.stage_index != state->index) {
        if (tty) EndProgressLine();
        state->index = p.stage_index;
        state->stage = p.stage;
        state->last_decile = -1;
      }
      if (p.total <= 1) return;  // no count worth a bar (e.g. "open", "save")
      if (!tty && p.done <= 0) return;
      const int done = std::min(p.done, p.total);
      const int width = 30, fill = width * done / p.total;
      const int decile = 10 * done / p.total;
      if (!tty && decile == state->last_decile) return;
      state->last_decile = decile;
      std::fprintf(stderr, "%s%s [%s%s] %d/%d", tty ? "\r" : "", p.stage.c_str(),
                   std::string(fill, '#').c_str(), std::string(width - fill, '.').c_str(), done,
                   p.total);
      if (tty && done < p.total) {
        g_line_open = true;
      } else {
        std::fputc('\n', stderr);
        g_line_open = false;
        if (tty) state->last_decile = 10;
      }
      std::fflush(stderr);
    });
  }
  context.OnLog([](JobLogLevel level, const std::string& line) {
    EndProgressLine();
    std::fprintf(stderr, "%s: %s\n", level == JobLogLevel::kWarning ? "warning" : "note",
                 line.c_str());
  });
}

}  // namespace mirrorcap::cli
