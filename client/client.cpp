#include "client/client.h"

#include <algorithm>
#include <fstream>
#include <map>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/types/quality_presets.h"
#include "common/wire/wire.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "tilecast/v1/render_service.grpc.pb.h"
#include "worker/image/image_io.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::client {
namespace {

namespace fs = std::filesystem;

// Jobs per ListJobs page: the protocol's default, named so that the paging loop is exercised
// on any farm with more jobs than that.
constexpr int kListJobsPageSize = 100;

// A stub on a channel with a connection of its own (see rpc::MakeChannel): each retry asks for
// a new one (Redial), so it connects as soon as the coordinator listens again.
absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> Stub(const CallOptions& call) {
  if (call.channel != nullptr) return v1::RenderService::NewStub(call.channel);
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      rpc::MakeChannel(call.coordinator, call.security, {}, /*private_connection=*/true);
  if (!channel.ok()) return channel.status();
  return v1::RenderService::NewStub(*channel);
}

// Before every attempt but the first: a fresh stub, unless the caller handed in its channel.
absl::Status Redial(const CallOptions& call, int* attempt,
                    std::unique_ptr<v1::RenderService::Stub>* stub) {
  if ((*attempt)++ == 0 || call.channel != nullptr) return absl::OkStatus();
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  *stub = *std::move(made);
  return absl::OkStatus();
}

void SetDeadline(grpc::ClientContext* context, absl::Duration timeout) {
  context->set_deadline(rpc::DeadlineAfter(timeout));
}

// Errors from the coordinator keep their code; the message says where it came from.
absl::Status Remote(const grpc::Status& status, const CallOptions& call) {
  absl::Status s = wire::FromGrpcStatus(status);
  if (s.code() == absl::StatusCode::kUnavailable && wire::ErrorReason(s) != wire::kReasonDraining) {
    return absl::UnavailableError(
        absl::StrCat("coordinator ", call.coordinator, " unreachable: ", status.error_message()));
  }
  return s;
}

RetryHooks Hooks(const CallOptions& call) {
  RetryHooks hooks;
  hooks.on_retry = call.on_retry;
  return hooks;
}

// A read-only unary call, retried while the coordinator is unavailable (each attempt with its
// own rpc_timeout deadline). `rpc` makes the call with the stub and context it is given.
absl::Status UnaryWithRetries(
    const CallOptions& call,
    const std::function<grpc::Status(v1::RenderService::Stub&, grpc::ClientContext*)>& rpc) {
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  std::unique_ptr<v1::RenderService::Stub> stub = *std::move(made);
  int attempt = 0;
  return RunWithRetries(call.retry, absl::InfiniteFuture(), Hooks(call),
                        [&](Backoff*) -> absl::Status {
                          if (absl::Status s = Redial(call, &attempt, &stub); !s.ok()) return s;
                          grpc::ClientContext context;
                          SetDeadline(&context, call.rpc_timeout);
                          grpc::Status s = rpc(*stub, &context);
                          return s.ok() ? absl::OkStatus() : Remote(s, call);
                        });
}

const char* StateName(v1::JobState s) {
  absl::StatusOr<JobState> state = wire::FromProto(s);
  return state.ok() ? JobStateName(*state) : "UNSPECIFIED";
}

double Seconds(const google::protobuf::Timestamp& a, const google::protobuf::Timestamp& b) {
  return absl::ToDoubleSeconds(wire::FromProto(b) - wire::FromProto(a));
}

Progress ToProgress(const v1::JobStatus& st) {
  Progress p;
  p.job_id = st.job_id();
  p.state = StateName(st.state());
  p.error = st.error();
  p.tiles_done = st.tiles_done();
  p.tiles_total = st.tiles_total();
  p.rays = st.rays().primary_rays() + st.rays().shadow_rays() + st.rays().secondary_rays();
  p.rays_per_second = st.rays_per_second();
  if (st.has_eta()) p.eta_seconds = absl::ToDoubleSeconds(wire::FromProto(st.eta()));
  if (st.has_start_time()) {
    p.elapsed_seconds = st.has_end_time() ? Seconds(st.start_time(), st.end_time()) : 0;
  }
  p.queue_position = st.queue_position();
  return p;
}

struct BundleFileOnDisk {
  fs::path path;
  std::string relative;
};

// The scene and its dependencies, with paths relative to the scene's folder (ListSceneDependencies
// refuses files outside it, as the worker would).
absl::StatusOr<std::vector<BundleFileOnDisk>> CollectBundle(const fs::path& scene,
                                                            std::string* scene_relative) {
  std::error_code ec;
  const fs::path scene_abs = fs::absolute(scene, ec).lexically_normal();
  if (!fs::is_regular_file(scene_abs, ec)) {
    return absl::NotFoundError(absl::StrCat("scene \"", scene.string(), "\": file not found"));
  }
  absl::StatusOr<std::vector<std::string>> deps = ListSceneDependencies(scene_abs);
  if (!deps.ok()) return deps.status();
  std::vector<fs::path> files{scene_abs};
  for (const std::string& d : *deps) {
    files.push_back((scene_abs.parent_path() / d).lexically_normal());
  }
  const fs::path root = scene_abs.parent_path();
  std::vector<BundleFileOnDisk> out;
  for (const fs::path& f : files) {
    if (!fs::is_regular_file(f, ec)) {
      return absl::NotFoundError(
          absl::StrCat("\"", f.string(), "\" (needed by the scene): file not found"));
    }
    out.push_back({f, f.lexically_relative(root).generic_string()});
  }
  *scene_relative = out.front().relative;
  return out;
}

absl::Status UploadFile(v1::RenderService::Stub& stub, const CallOptions& call,
                        const fs::path& path, const std::string& digest, int64_t size) {
  grpc::ClientContext context;
  // Generous per-file deadline: rpc_timeout plus 1 s per 10 MiB.
  SetDeadline(&context, call.rpc_timeout + absl::Seconds(size / (10 << 20)));
  v1::UploadBlobResponse response;
  auto writer = stub.UploadBlob(&context, &response);
  std::ifstream in(path, std::ios::binary);
  v1::UploadBlobRequest chunk;
  chunk.set_digest(digest);
  chunk.set_size_bytes(size);
  int64_t sent = 0;
  do {
    const int64_t n = std::min<int64_t>(rpc::kChunkBytes, size - sent);
    chunk.mutable_data()->resize(size_t(n));
    in.read(chunk.mutable_data()->data(), n);
    if (in.gcount() != n) {
      return absl::DataLossError(absl::StrCat("\"", path.string(), "\": changed while uploading"));
    }
    if (!writer->Write(chunk)) break;
    sent += n;
    chunk.clear_digest();
    chunk.clear_size_bytes();
  } while (sent < size);
  writer->WritesDone();
  grpc::Status status = writer->Finish();
  if (!status.ok()) return Remote(status, call);
  return absl::OkStatus();
}

// The job's filter: --filter's type (or the scene's filter), then the parameter flags, checked
// here so that a bad value fails before anything is uploaded, naming the flag.
absl::StatusOr<PixelFilter> ResolveFilter(const JobRequest& request, const PixelFilter& scene) {
  PixelFilter filter = scene;
  if (request.filter) filter = PixelFilter{.type = *request.filter};
  const std::string type(PixelFilterName(filter.type));
  const std::string from = request.filter ? "--filter" : "the scene's render.filter";
  struct Param {
    const char* flag;
    const std::optional<double>& value;
    double* field;
    bool allowed;
    const char* owner;
  };
  const Param params[] = {
      {"--filter-radius", request.filter_radius, &filter.radius, true, ""},
      {"--filter-sigma", request.filter_sigma, &filter.sigma,
       filter.type == PixelFilterType::kGaussian, "gaussian"},
      {"--filter-b", request.filter_b, &filter.b, filter.type == PixelFilterType::kMitchell,
       "mitchell"},
      {"--filter-c", request.filter_c, &filter.c, filter.type == PixelFilterType::kMitchell,
       "mitchell"},
  };
  for (const Param& p : params) {
    if (!p.value) continue;
    if (!p.allowed) {
      return absl::InvalidArgumentError(absl::StrCat(
          p.flag, ": only for the ", p.owner, " filter; the filter is ", type, " (", from, ")"));
    }
    *p.field = *p.value;
  }
  if (absl::Status valid = ValidatePixelFilter(filter); !valid.ok()) {
    // "filter.radius: ..." -> "--filter-radius: ...": the flag names the field.
    std::string message(valid.message());
    message.replace(0, std::string_view("filter.").size(), "--filter-");
    return absl::InvalidArgumentError(message);
  }
  return filter;
}

}  // namespace

absl::StatusOr<Submitted> Submit(const CallOptions& call, const JobRequest& request) {
  absl::StatusOr<ImageFormat> format = ImageFormatFromName(request.format);
  if (!format.ok()) return format.status();
  Submitted result;
  // Scene defaults (and a full local validation with messages naming the field).
  RenderDefaults defaults;
  const bool preset = !request.quality.empty();
  if (preset) {
    // Fail before uploading anything; the coordinator checks the name again.
    if (absl::StatusOr<QualityPreset> p = FindQualityPreset(request.quality); !p.ok()) {
      return p.status();
    }
  }
  if (!request.width || !request.height || (!preset && (!request.spp || !request.max_depth))) {
    // The whole scene is checked, its mesh files found but not imported: a 5 M-triangle mesh
    // is read once, by the worker, not also here (docs/scene-format.md, "Where scenes are
    // checked").
    absl::StatusOr<RenderDefaults> checked = CheckSceneFile(request.scene);
    if (!checked.ok()) return checked.status();
    defaults = *checked;
  } else if (!request.filter) {
    // Every other value was given, but the scene's filter is still needed: read only the
    // scene's defaults, without importing its meshes (a job-per-second client, like the
    // soak test, would otherwise import them for every job).
    absl::StatusOr<RenderDefaults> scene_defaults = LoadSceneDefaults(request.scene);
    if (!scene_defaults.ok()) return scene_defaults.status();
    defaults = *scene_defaults;
  }
  absl::StatusOr<PixelFilter> filter = ResolveFilter(request, defaults.filter);
  if (!filter.ok()) return filter.status();
  std::string scene_relative;
  absl::StatusOr<std::vector<BundleFileOnDisk>> files =
      CollectBundle(request.scene, &scene_relative);
  if (!files.ok()) return files.status();
  v1::SubmitJobRequest submit;
  auto* bundle = submit.mutable_bundle();
  bundle->set_scene_path(scene_relative);
  std::map<std::string, std::pair<fs::path, int64_t>> by_digest;
  for (const BundleFileOnDisk& f : *files) {
    absl::StatusOr<std::string> digest = rpc::Sha256File(f.path);
    if (!digest.ok()) return digest.status();
    std::error_code ec;
    const int64_t size = int64_t(fs::file_size(f.path, ec));
    auto* bf = bundle->add_files();
    bf->set_path(f.relative);
    bf->set_digest(*digest);
    bf->set_size_bytes(size);
    by_digest[*digest] = {f.path, size};
  }
  result.upload.files = bundle->files_size();
  auto* settings = submit.mutable_settings();
  settings->set_width(request.width.value_or(defaults.width));
  settings->set_height(request.height.value_or(defaults.height));
  // With a preset, knobs the user did not set stay unset for the coordinator to fill from it
  // (explicit flag > preset > scene default).
  if (request.spp || !preset) settings->set_spp(request.spp.value_or(defaults.spp));
  if (request.max_depth || !preset) {
    settings->set_max_depth(request.max_depth.value_or(defaults.max_depth));
  }
  if (request.light_samples) settings->set_light_samples(*request.light_samples);
  if (request.min_ray_weight) settings->set_min_ray_weight(*request.min_ray_weight);
  // Left out for the box, so such a job's request is what it was before filters existed.
  if (!(*filter == PixelFilter{})) *settings->mutable_filter() = wire::ToProto(*filter);
  submit.set_quality(request.quality);
  settings->set_seed(request.seed);
  submit.set_tile_size(request.tile_size);
  submit.set_priority(request.priority);
  submit.set_format(wire::ToProto(*format));
  submit.set_tile_precision(wire::ToProto(request.tile_precision));
  submit.set_label(request.label.empty() ? request.scene.filename().string() : request.label);
  // One id for every attempt: if the coordinator created the job and then went away before it
  // answered, the retry gets that job back instead of a second one (docs/protocol.md).
  submit.set_request_id(NewRequestId());
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  auto stub = *std::move(made);
  v1::FindMissingBlobsRequest find;
  for (const auto& [digest, file] : by_digest) find.add_digests(digest);
  v1::SubmitJobResponse response;
  int attempt = 0;
  // The whole sequence is one attempt: a restarted coordinator may have lost uploads that were
  // not yet stored, so FindMissingBlobs is asked again each time.
  absl::Status submitted = RunWithRetries(
      call.retry, absl::Now() + call.wait_timeout, Hooks(call), [&](Backoff*) -> absl::Status {
        if (absl::Status s = Redial(call, &attempt, &stub); !s.ok()) return s;
        result.upload.files_uploaded = 0;
        result.upload.bytes_uploaded = 0;
        v1::FindMissingBlobsResponse missing;
        {
          grpc::ClientContext context;
          SetDeadline(&context, call.rpc_timeout);
          grpc::Status s = stub->FindMissingBlobs(&context, find, &missing);
          if (!s.ok()) return Remote(s, call);
        }
        for (const std::string& digest : missing.missing_digests()) {
          const auto& [path, size] = by_digest[digest];
          if (absl::Status s = UploadFile(*stub, call, path, digest, size); !s.ok()) return s;
          ++result.upload.files_uploaded;
          result.upload.bytes_uploaded += size;
        }
        grpc::ClientContext context;
        SetDeadline(&context, call.rpc_timeout);
        response.Clear();
        grpc::Status s = stub->SubmitJob(&context, submit, &response);
        return s.ok() ? absl::OkStatus() : Remote(s, call);
      });
  if (!submitted.ok()) return submitted;
  result.job_id = response.job_id();
  // The coordinator's resolved settings (the preset's values filled in).
  result.width = response.status().settings().width();
  result.height = response.status().settings().height();
  result.spp = response.status().settings().spp();
  return result;
}

absl::StatusOr<Progress> Watch(const CallOptions& call, const std::string& job_id,
                               const std::function<void(const Progress&)>& on_progress) {
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  auto stub = *std::move(made);
  const absl::Time deadline = absl::Now() + call.wait_timeout;
  v1::WatchJobRequest request;
  request.set_job_id(job_id);
  request.set_interval_ms(200);
  Progress last;
  bool any = false;
  bool reconnecting = false;
  int attempt = 0;
  absl::Status watched =
      RunWithRetries(call.retry, deadline, Hooks(call), [&](Backoff* backoff) -> absl::Status {
        if (absl::Status s = Redial(call, &attempt, &stub); !s.ok()) return s;
        grpc::ClientContext context;
        context.set_deadline(absl::ToChronoTime(deadline));
        auto reader = stub->WatchJob(&context, request);
        v1::WatchJobResponse message;
        while (reader->Read(&message)) {
          last = ToProgress(message.status());
          any = true;
          backoff->Reset();  // The coordinator is back: a later break is a new outage.
          if (on_progress) on_progress(last);
        }
        grpc::Status s = reader->Finish();
        if (s.ok()) return absl::OkStatus();
        absl::Status error = Remote(s, call);
        if (reconnecting && error.code() == absl::StatusCode::kNotFound) {
          // The job existed when the stream broke: the coordinator came back without it (a
          // fresh --data-dir, or one that keeps no jobs). Waiting longer would not bring it back.
          return absl::NotFoundError(absl::StrCat("job ", job_id, " is gone: coordinator ",
                                                  call.coordinator, " came back without it (",
                                                  error.message(), ")"));
        }
        reconnecting = true;
        return error;
      });
  if (!watched.ok()) return watched;
  if (!any) return absl::InternalError("watch ended without a status");
  return last;
}

absl::Status FetchImage(const CallOptions& call, const std::string& job_id, const fs::path& out) {
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  auto stub = *std::move(made);
  // Beside the output (same file system, so the rename is atomic), renamed only when complete.
  const fs::path temp = out.string() + ".part";
  std::ofstream file(temp, std::ios::binary | std::ios::trunc);
  if (!file)
    return absl::PermissionDeniedError(absl::StrCat("-o \"", out.string(), "\": cannot write"));
  v1::ImageFormat format = v1::IMAGE_FORMAT_UNSPECIFIED;
  int64_t written = 0, total = -1;
  int attempt = 0;
  absl::Status fetched = RunWithRetries(
      call.retry, absl::InfiniteFuture(), Hooks(call), [&](Backoff* backoff) -> absl::Status {
        if (absl::Status s = Redial(call, &attempt, &stub); !s.ok()) return s;
        grpc::ClientContext context;
        SetDeadline(&context, call.rpc_timeout * 10);
        v1::FetchImageRequest request;
        request.set_job_id(job_id);
        request.set_offset(written);  // A retry resumes where the broken stream stopped.
        auto reader = stub->FetchImage(&context, request);
        v1::FetchImageResponse chunk;
        bool first = true;
        absl::Status bad;
        while (bad.ok() && reader->Read(&chunk)) {
          if (first) {
            first = false;
            if (total >= 0 && chunk.size_bytes() != total) {
              bad = absl::DataLossError(absl::StrCat("image of ", job_id, " changed size from ",
                                                     total, " to ", chunk.size_bytes(),
                                                     " bytes while fetched"));
              break;
            }
            total = chunk.size_bytes();
          }
          if (chunk.format() != v1::IMAGE_FORMAT_UNSPECIFIED) format = chunk.format();
          if (written + int64_t(chunk.data().size()) > total) {
            // A coordinator that ignored `offset` sends the image from its start again.
            bad = absl::DataLossError(absl::StrCat(
                "image of ", job_id, ": more than size_bytes=", total, " bytes received"));
            break;
          }
          file.write(chunk.data().data(), std::streamsize(chunk.data().size()));
          if (!file) {
            bad = absl::DataLossError(absl::StrCat("writing \"", temp.string(), "\" failed"));
            break;
          }
          written += int64_t(chunk.data().size());
          if (!chunk.data().empty()) backoff->Reset();
        }
        if (!bad.ok()) {
          context.TryCancel();
          reader->Finish().ok();  // Cancelled by us: its status says nothing new.
          return bad;
        }
        grpc::Status s = reader->Finish();
        if (!s.ok()) return Remote(s, call);
        if (written != total) {
          return absl::DataLossError(
              absl::StrCat("image of ", job_id, " ended at ", written, " of ", total, " bytes"));
        }
        return absl::OkStatus();
      });
  file.close();
  std::error_code ec;
  if (fetched.ok() && !file) {
    fetched = absl::DataLossError(absl::StrCat("writing \"", out.string(), "\" failed"));
  }
  if (!fetched.ok()) {
    fs::remove(temp, ec);
    return fetched;
  }
  // The bytes are the job's encoding; a file named for another one would mislead every reader.
  absl::StatusOr<ImageFormat> stored = wire::FromProto(format);
  absl::StatusOr<ImageFormat> wanted = ImageFormatFromPath(out);
  if (stored.ok() && wanted.ok() && *stored != *wanted) {
    fs::remove(temp, ec);
    return absl::InvalidArgumentError(absl::StrCat("-o \"", out.string(), "\": the job's image is ",
                                                   ImageFormatExtension(*stored),
                                                   "; name the file with that extension"));
  }
  fs::rename(temp, out, ec);
  if (ec)
    return absl::PermissionDeniedError(absl::StrCat("-o \"", out.string(), "\": ", ec.message()));
  return absl::OkStatus();
}

absl::StatusOr<Progress> Cancel(const CallOptions& call, const std::string& job_id) {
  absl::StatusOr<std::unique_ptr<v1::RenderService::Stub>> made = Stub(call);
  if (!made.ok()) return made.status();
  auto stub = *std::move(made);
  grpc::ClientContext context;
  SetDeadline(&context, call.rpc_timeout);
  v1::CancelJobRequest request;
  request.set_job_id(job_id);
  v1::CancelJobResponse response;
  grpc::Status s = stub->CancelJob(&context, request, &response);
  if (!s.ok()) return Remote(s, call);
  return ToProgress(response.status());
}

namespace {
std::string JobLine(const v1::JobStatus& st) {
  const Progress p = ToProgress(st);
  std::string line = absl::StrFormat(
      "%-36s %-9s %5.1f%% %lld/%lld tiles  %dx%d spp=%d tile=%d prio=%d%s  %.1f Mrays/s  %s",
      st.job_id(), p.state, p.tiles_total ? 100.0 * p.tiles_done / p.tiles_total : 0.0,
      p.tiles_done, p.tiles_total, st.settings().width(), st.settings().height(),
      st.settings().spp(), st.tile_size(), st.priority(),
      st.tile_precision() == v1::TILE_PRECISION_FLOAT16 ? " float16" : "", p.rays_per_second * 1e-6,
      st.label());
  if (p.queue_position >= 0) line += absl::StrCat("  queue_position=", p.queue_position);
  if (!p.error.empty()) line += absl::StrCat("  error=\"", p.error, "\"");
  return line;
}
}  // namespace

absl::StatusOr<std::string> DescribeJob(const CallOptions& call, const std::string& job_id) {
  v1::GetJobRequest request;
  request.set_job_id(job_id);
  v1::GetJobResponse response;
  absl::Status s =
      UnaryWithRetries(call, [&](v1::RenderService::Stub& stub, grpc::ClientContext* context) {
        return stub.GetJob(context, request, &response);
      });
  if (!s.ok()) return s;
  const v1::JobStatus& st = response.status();
  std::string out = JobLine(st) + "\n";
  for (const auto& w : st.worker_tiles()) {
    out += absl::StrFormat("  worker %-6s %lld tiles\n", w.worker_id(), w.tiles());
  }
  return out;
}

absl::StatusOr<std::string> ListJobs(const CallOptions& call) {
  v1::ListJobsRequest request;
  request.set_page_size(kListJobsPageSize);
  std::string out;
  // Page after page until the coordinator says there is none left (a coordinator without
  // paging answers everything with an empty token at once).
  while (true) {
    v1::ListJobsResponse response;
    absl::Status s =
        UnaryWithRetries(call, [&](v1::RenderService::Stub& stub, grpc::ClientContext* context) {
          return stub.ListJobs(context, request, &response);
        });
    if (!s.ok()) return s;
    for (const auto& st : response.jobs()) out += JobLine(st) + "\n";
    if (response.next_page_token().empty()) break;
    if (response.next_page_token() == request.page_token()) {
      return absl::InternalError(absl::StrCat("ListJobs: coordinator ", call.coordinator,
                                              " returned the same next_page_token twice"));
    }
    request.set_page_token(response.next_page_token());
  }
  if (out.empty()) out = "no jobs\n";
  return out;
}

absl::StatusOr<std::string> ListWorkers(const CallOptions& call) {
  v1::ListWorkersResponse response;
  absl::Status s =
      UnaryWithRetries(call, [&](v1::RenderService::Stub& stub, grpc::ClientContext* context) {
        return stub.ListWorkers(context, v1::ListWorkersRequest(), &response);
      });
  if (!s.ok()) return s;
  std::string out;
  for (const auto& w : response.workers()) {
    const auto& c = w.counters();
    out += absl::StrFormat(
        "%-6s %-8s threads=%d in_flight=%d window=%d credited=%lld rendered=%lld "
        "scene_builds=%lld cache_hits=%lld files_fetched=%lld cached_scenes=%d cache_mb=%.1f "
        "name=%s peer=%s\n",
        w.worker_id(), w.state() == v1::WORKER_STATE_DRAINING ? "DRAINING" : "ACTIVE", w.threads(),
        w.tiles_in_flight(), w.window(), w.tiles_credited(), c.tiles_rendered(), c.scene_builds(),
        c.scene_cache_hits(), c.files_fetched(), c.cached_scenes(), c.cache_bytes() / 1048576.0,
        w.name(), w.peer());
  }
  const auto& st = response.stats();
  out += absl::StrFormat(
      "coordinator: workers=%d jobs_submitted=%lld files_uploaded=%lld bytes_uploaded=%lld "
      "files_stored=%lld files_served=%lld tiles_dispatched=%lld duplicates=%lld "
      "duplicate_results=%lld tiles_requeued=%lld tiles_returned=%lld workers_lost=%lld "
      "draining=%s\n",
      response.workers_size(), st.jobs_submitted(), st.files_uploaded(), st.bytes_uploaded(),
      st.files_stored(), st.files_served(), st.tiles_dispatched(), st.duplicates_dispatched(),
      st.duplicate_results(), st.tiles_requeued(), st.tiles_returned(), st.workers_lost(),
      st.draining() ? "yes" : "no");
  out += absl::StrFormat(
      "store: jobs_recovered=%lld tiles_recovered=%lld jobs_expired=%lld jobs_refused_memory=%lld "
      "memory_reserved_mb=%.1f\n",
      st.jobs_recovered(), st.tiles_recovered(), st.jobs_expired(), st.jobs_refused_memory(),
      st.memory_reserved_bytes() / 1048576.0);
  return out;
}

absl::StatusOr<std::string> CheckHealth(const std::string& address,
                                        const rpc::ClientSecurity& security,
                                        const std::string& service, absl::Duration timeout) {
  absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
      rpc::MakeChannel(address, security, {}, /*private_connection=*/true);
  if (!channel.ok()) return channel.status();
  auto stub = grpc::health::v1::Health::NewStub(*channel);
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(timeout));
  // No wait_for_ready: a refused connection is reported at once with its cause; a container
  // still starting is covered by the probe's start period, not by this call.
  grpc::health::v1::HealthCheckRequest request;
  request.set_service(service);
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = stub->Check(&context, request, &response);
  if (!status.ok()) {
    const absl::Status failed = wire::FromGrpcStatus(status);
    return absl::Status(failed.code(),
                        absl::StrCat(address, ": health check failed: ", failed.message()));
  }
  return grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
}

}  // namespace tilecast::client
