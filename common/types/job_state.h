// The life-cycle states of a render job (docs/job-lifecycle.md), shared by the coordinator, which
// owns the transitions (server/job_table.h), and the CLI, which prints them.
#pragma once

namespace tilecast {

enum class JobState { kQueued, kRunning, kCompleted, kFailed, kCancelled };

const char* JobStateName(JobState state);  // "QUEUED", ...
bool IsTerminal(JobState state);           // COMPLETED, FAILED or CANCELLED.

}  // namespace tilecast
