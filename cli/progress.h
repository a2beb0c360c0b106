#pragma once
// Progress of a job on stderr: on a terminal one bar per stage redrawn in place, elsewhere a
// full line per stage each 10 % (so an error always starts on its own line), and the job's
// log lines as "warning: ..." / "note: ...".

#include "mirrorcap/jobs/job.h"

namespace mirrorcap::cli {

// Prints `context`'s progress and log while a job runs (listeners set on the context).
void AttachProgress(JobContext& context, bool quiet = false);

// Ends a bar left open on a terminal with a newline (main calls it before an error).
void EndProgressLine();

}  // namespace mirrorcap::cli
