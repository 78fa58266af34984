#include "server/job_table.h"

#include <sys/random.h>

#include <algorithm>
#include <cerrno>
#include <iterator>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace tilecast::server {

absl::Status CheckTransition(JobState from, JobState to) {
  bool ok = false;
  switch (from) {
    case JobState::kQueued:
      ok = to == JobState::kRunning || to == JobState::kFailed || to == JobState::kCancelled;
      break;
    case JobState::kRunning:
      ok = to == JobState::kCompleted || to == JobState::kFailed || to == JobState::kCancelled;
      break;
    default:
      break;
  }
  if (ok) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat("job is ", JobStateName(from),
                                                    IsTerminal(from) ? " (finished)" : "",
                                                    "; cannot become ", JobStateName(to)));
}

namespace {

// "job-" + 32 lowercase hex digits of 128 random bits from the kernel's CSPRNG: ids are
// capabilities on an unauthenticated coordinator and must not be guessable from one another.
std::string NewJobId() {
  unsigned char bytes[16];
  size_t filled = 0;
  for (int attempt = 0; filled < sizeof bytes && attempt < 100; ++attempt) {
    const ssize_t n = getrandom(bytes + filled, sizeof bytes - filled, 0);
    if (n > 0)
      filled += size_t(n);
    else if (errno != EINTR)
      break;
  }
  // getrandom(2) never fails on a kernel that has it (>= 3.17) once the pool is seeded;
  // handing out a predictable id instead would be worse than stopping.
  if (filled != sizeof bytes) std::abort();
  return absl::StrCat("job-", absl::BytesToHexString(absl::string_view(
                                  reinterpret_cast<const char*>(bytes), sizeof bytes)));
}

}  // namespace

JobRecord JobTable::NewRecord(JobSpec spec, int64_t tiles_total, absl::Time now) const {
  JobRecord job;
  do {
    job.id = NewJobId();
  } while (by_id_.contains(job.id));
  job.spec = std::move(spec);
  job.create_time = now;
  job.tiles_total = tiles_total;
  return job;
}

JobRecord& JobTable::Insert(JobRecord record) {
  auto job = std::make_unique<JobRecord>(std::move(record));
  JobRecord& ref = *job;
  by_id_[job->id] = job->number;
  if (!job->request_id.empty()) by_request_[{job->owner, job->request_id}] = job->number;
  jobs_[job->number] = std::move(job);
  return ref;
}

JobRecord& JobTable::Create(JobSpec spec, int64_t tiles_total, absl::Time now) {
  JobRecord job = NewRecord(std::move(spec), tiles_total, now);
  job.number = jobs_.empty() ? 1 : jobs_.rbegin()->first + 1;
  return Insert(std::move(job));
}

void JobTable::Erase(uint64_t number) {
  auto it = jobs_.find(number);
  if (it == jobs_.end()) return;
  by_id_.erase(it->second->id);
  if (!it->second->request_id.empty()) {
    by_request_.erase({it->second->owner, it->second->request_id});
  }
  jobs_.erase(it);
}

JobRecord* JobTable::FindByRequest(std::string_view owner, std::string_view request_id) {
  auto it = by_request_.find(std::pair<std::string, std::string>(owner, request_id));
  return it == by_request_.end() ? nullptr : Find(it->second);
}

JobRecord* JobTable::Find(std::string_view id) {
  auto it = by_id_.find(id);
  return it == by_id_.end() ? nullptr : Find(it->second);
}

JobRecord* JobTable::Find(uint64_t number) {
  auto it = jobs_.find(number);
  return it == jobs_.end() ? nullptr : it->second.get();
}

absl::Status JobTable::Transition(JobRecord& job, JobState to, absl::Time now, std::string error) {
  if (absl::Status s = CheckTransition(job.state, to); !s.ok()) return s;
  if (to == JobState::kRunning) job.start_time = now;
  if (IsTerminal(to)) {
    job.end_time = now;
    if (job.start_time == absl::InfinitePast()) job.start_time = now;
  }
  job.state = to;
  job.error = std::move(error);
  return absl::OkStatus();
}

int64_t JobTable::CountUnfinished() const {
  int64_t n = 0;
  for (const auto& [number, job] : jobs_) n += IsTerminal(job->state) ? 0 : 1;
  return n;
}

std::map<JobState, int64_t> JobTable::CountByState() const {
  std::map<JobState, int64_t> counts;
  for (JobState state : {JobState::kQueued, JobState::kRunning, JobState::kCompleted,
                         JobState::kFailed, JobState::kCancelled}) {
    counts[state] = 0;
  }
  for (const auto& [number, job] : jobs_) ++counts[job->state];
  return counts;
}

void JobTable::VisitNewestFirst(uint64_t below,
                                const std::function<bool(const JobRecord&)>& visit) const {
  for (auto it = std::make_reverse_iterator(jobs_.lower_bound(below)); it != jobs_.rend(); ++it) {
    if (!visit(*it->second)) return;
  }
}

std::vector<const JobRecord*> JobTable::FinishedOldestFirst() const {
  std::vector<const JobRecord*> out;
  for (const auto& [number, job] : jobs_) {
    if (IsTerminal(job->state)) out.push_back(job.get());
  }
  std::stable_sort(out.begin(), out.end(), [](const JobRecord* a, const JobRecord* b) {
    return a->end_time < b->end_time;
  });
  return out;
}

}  // namespace tilecast::server
