// Coordinator state, client-facing half: blobs, job submission and queries, watchers.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <set>
#include <system_error>

#include "absl/strings/ascii.h"
#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/rpc/digest.h"
#include "common/types/bundle_path.h"
#include "common/types/quality_presets.h"
#include "common/wire/wire.h"
#include "server/band_assembler.h"
#include "server/coordinator_impl.h"

namespace tilecast::server {

namespace fs = std::filesystem;

constexpr int kMinPriority = -100;
constexpr int kMaxPriority = 100;

// ---- Blobs -------------------------------------------------------------------------------

bool Coordinator::Impl::BlobVisibleLocked(const Principal& caller, const std::string& digest) {
  if (!blobs_.contains(digest)) return false;
  if (!auth_->enabled()) return true;
  auto users = blob_users_.find(digest);
  return users != blob_users_.end() && users->second.contains(caller.name);
}

absl::Status Coordinator::Impl::FindMissingBlobs(const Principal& caller,
                                                 const v1::FindMissingBlobsRequest& request,
                                                 v1::FindMissingBlobsResponse* response) {
  if (request.digests_size() > 10000) {
    return absl::InvalidArgumentError("digests: at most 10000 per request");
  }
  for (int i = 0; i < request.digests_size(); ++i) {
    if (!rpc::IsHexDigest(request.digests(i))) {
      return absl::InvalidArgumentError(
          absl::StrCat("digests[", i, "]: not a lowercase hex SHA-256"));
    }
  }
  MutexLock lock(&mu_);
  for (const auto& d : request.digests()) {
    if (!BlobVisibleLocked(caller, d)) response->add_missing_digests(d);
  }
  return absl::OkStatus();
}

absl::Status Coordinator::Impl::CheckUpload(const std::string& digest, int64_t size_bytes) {
  if (draining_) {
    return wire::WithReason(
        absl::UnavailableError("coordinator is draining; not accepting uploads"),
        wire::kReasonDraining);
  }
  if (!rpc::IsHexDigest(digest)) {
    return absl::InvalidArgumentError(
        "digest: required in the first message, lowercase hex "
        "SHA-256 (64 characters)");
  }
  if (size_bytes < 0) return absl::InvalidArgumentError("size_bytes: must be >= 0");
  if (size_bytes > options_.max_bundle_bytes) {
    return absl::ResourceExhaustedError(
        absl::StrCat("size_bytes: ", size_bytes, " bytes exceeds the coordinator's limit of ",
                     options_.max_bundle_bytes, " bytes per scene (--max-bundle-mb)"));
  }
  return absl::OkStatus();
}

fs::path Coordinator::Impl::NewUploadPath() {
  return options_.data_dir / "uploads" / absl::StrCat("upload-", upload_seq_.fetch_add(1));
}

absl::Status Coordinator::Impl::CommitUpload(const Principal& caller, const fs::path& temp,
                                             const std::string& digest, const std::string& hash,
                                             int64_t size_bytes, bool* stored) {
  std::error_code ec;
  const int64_t actual = int64_t(fs::file_size(temp, ec));
  if (ec || actual != size_bytes) {
    fs::remove(temp, ec);
    return absl::InvalidArgumentError(
        absl::StrCat("size_bytes: declared ", size_bytes, " bytes, received ", ec ? 0 : actual));
  }
  if (hash != digest) {
    fs::remove(temp, ec);
    return absl::InvalidArgumentError(
        absl::StrCat("digest: the data hashes to ", hash, ", not ", digest));
  }
  MutexLock lock(&mu_);
  // `stored` answers for this caller: whether another user had the file is not theirs to learn.
  *stored = !BlobVisibleLocked(caller, digest);
  if (!blobs_.contains(digest)) {
    fs::rename(temp, options_.data_dir / "blobs" / digest, ec);
    if (ec) return absl::InternalError(absl::StrCat("storing upload: ", ec.message()));
    blobs_.emplace(digest, actual);
    stats_.set_files_uploaded(stats_.files_uploaded() + 1);
    stats_.set_bytes_uploaded(stats_.bytes_uploaded() + size_bytes);
    stats_.set_files_stored(int64_t(blobs_.size()));
  } else {
    fs::remove(temp, ec);
  }
  if (auth_->enabled() && blob_users_[digest].insert(caller.name).second) {
    // Who may use the file must survive a restart like the file itself.
    if (absl::Status owner = store_->AddBlobUser(digest, caller.name); !owner.ok()) {
      blob_users_[digest].erase(caller.name);
      return owner;
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<fs::path> Coordinator::Impl::BlobPath(const std::string& digest,
                                                     const std::string& peer) {
  MutexLock lock(&mu_);
  bool assigned = !auth_->enabled();
  // FetchBlob is a call of its own on the worker's channel, which gRPC multiplexes onto the
  // connection of its Attach stream: the peer address names the registered worker.
  for (const auto& [number, worker] : workers_) {
    if (assigned) break;
    if (worker.conn->peer() != peer) continue;
    for (JobNumber job_number : worker.known_jobs) {
      const JobRecord* job = jobs_.Find(job_number);
      if (job == nullptr) continue;
      for (const BundleFileRef& file : job->spec.files) assigned |= file.digest == digest;
    }
  }
  if (!blobs_.contains(digest) || !assigned) {
    // The same answer whether the file is absent or only not this worker's to read.
    return absl::NotFoundError(absl::StrCat("digest: no stored file ", digest));
  }
  return options_.data_dir / "blobs" / digest;
}

void Coordinator::Impl::CountFileServed() {
  MutexLock lock(&mu_);
  stats_.set_files_served(stats_.files_served() + 1);
}

// ---- Jobs ---------------------------------------------------------------------------------

absl::Status Coordinator::Impl::ValidateSubmit(const v1::SubmitJobRequest& request, JobSpec* spec) {
  const v1::SceneBundle& bundle = request.bundle();
  if (bundle.files_size() == 0) {
    return absl::InvalidArgumentError("bundle.files: must list at least the scene file");
  }
  if (bundle.files_size() > 10000) {
    return absl::InvalidArgumentError("bundle.files: at most 10000 files");
  }
  std::set<std::string> paths;
  for (int i = 0; i < bundle.files_size(); ++i) {
    const v1::BundleFile& f = bundle.files(i);
    const std::string field = absl::StrCat("bundle.files[", i, "]");
    if (absl::Status path = CheckBundlePath(f.path()); !path.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".path: ", path.message()));
    }
    if (!paths.insert(f.path()).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".path: \"", f.path(), "\" listed twice"));
    }
    if (!rpc::IsHexDigest(f.digest())) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".digest: not a lowercase hex SHA-256"));
    }
    if (f.size_bytes() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".size_bytes: must be >= 0"));
    }
    spec->files.push_back({f.path(), f.digest(), f.size_bytes()});
  }
  if (!paths.contains(bundle.scene_path())) {
    return absl::InvalidArgumentError(absl::StrCat("bundle.scene_path: \"", bundle.scene_path(),
                                                   "\" is not one of bundle.files"));
  }
  v1::RenderSettings s = request.settings();
  if (!request.quality().empty()) {
    absl::StatusOr<QualityPreset> preset = FindQualityPreset(request.quality());
    if (!preset.ok()) return preset.status();  // "quality: unknown preset ..."
    if (s.spp() == 0) s.set_spp(preset->spp);
    if (!s.has_max_depth()) s.set_max_depth(preset->max_depth);
    if (s.light_samples() == 0) s.set_light_samples(preset->light_samples);
    if (!s.has_min_ray_weight()) s.set_min_ray_weight(preset->min_ray_weight);
  }
  if (s.width() < 1) return absl::InvalidArgumentError("settings.width: must be >= 1");
  if (s.height() < 1) return absl::InvalidArgumentError("settings.height: must be >= 1");
  if (s.spp() < 1) return absl::InvalidArgumentError("settings.spp: must be >= 1");
  if (!s.has_max_depth() || s.max_depth() < 0) {
    return absl::InvalidArgumentError("settings.max_depth: required, must be >= 0");
  }
  if (s.light_samples() < 0) {
    return absl::InvalidArgumentError("settings.light_samples: must be >= 0");
  }
  const int64_t pixels = int64_t(s.width()) * s.height();
  if (pixels > options_.max_image_pixels) {
    return absl::ResourceExhaustedError(
        absl::StrCat("settings.width x settings.height: ", s.width(), "x", s.height(), " = ",
                     pixels, " pixels exceeds the coordinator's limit of ",
                     options_.max_image_pixels, " (--max-image-pixels)"));
  }
  spec->settings = wire::FromProto(s);
  if (s.has_filter()) {
    // The plain FromProto above reads a bad filter as the box; this one says what is wrong.
    absl::StatusOr<PixelFilter> filter = wire::FromProto(s.filter(), "settings.filter");
    if (!filter.ok()) return filter.status();  // "settings.filter.type: required when ..."
    spec->settings.filter = *filter;
  }
  if (absl::Status core = ValidateRenderSettings(spec->settings); !core.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("settings.", core.message()));
  }
  if (request.tile_size() < 0) return absl::InvalidArgumentError("tile_size: must be >= 0");
  spec->tile_size = request.tile_size() == 0 ? options_.default_tile_size : request.tile_size();
  // `auto` (0) is sized in SubmitJob, which knows the workers; AutoTileSize's sizes are
  // kSmallestAutoTile to kLargestAutoTile, within the limits below whenever the smallest is.
  const int checked_tile = spec->tile_size == 0 ? kSmallestAutoTile : spec->tile_size;
  const int64_t tile_pixels =
      int64_t(std::min(checked_tile, s.width())) * std::min(checked_tile, s.height());
  if (tile_pixels > options_.max_tile_pixels) {
    return absl::ResourceExhaustedError(
        absl::StrCat("tile_size: tiles of ", tile_pixels, " pixels exceed the limit of ",
                     options_.max_tile_pixels, " pixels per tile message"));
  }
  const int64_t tiles = TileCount(s.width(), s.height(), checked_tile);
  if (tiles > options_.max_tiles_per_job) {
    return absl::ResourceExhaustedError(absl::StrCat("tile_size: ", tiles,
                                                     " tiles exceed the limit of ",
                                                     options_.max_tiles_per_job, " per job"));
  }
  if (request.priority() < kMinPriority || request.priority() > kMaxPriority) {
    return absl::InvalidArgumentError(
        absl::StrCat("priority: must be in [", kMinPriority, ", ", kMaxPriority, "]"));
  }
  spec->priority = request.priority();
  absl::StatusOr<ImageFormat> format = wire::FromProto(request.format());
  if (!format.ok()) return format.status();  // "format: required (EXR, PNG, TIFF or JPEG) ..."
  spec->format = *format;
  absl::StatusOr<TilePrecision> precision = wire::FromProto(request.tile_precision());
  if (!precision.ok()) return precision.status();  // "tile_precision: 7 is not ..."
  spec->tile_precision = *precision;
  if (request.label().size() > 256) {
    return absl::InvalidArgumentError("label: at most 256 bytes");
  }
  spec->label = request.label();
  if (request.request_id().size() > 64 ||
      !std::all_of(request.request_id().begin(), request.request_id().end(), [](char c) {
        return absl::ascii_isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' ||
               c == '.';
      })) {
    return absl::InvalidArgumentError("request_id: 1..64 characters of [A-Za-z0-9_.-], or empty");
  }
  spec->scene_path = bundle.scene_path();
  spec->bundle_digest = rpc::BundleDigest(bundle);
  return absl::OkStatus();
}

absl::Status Coordinator::Impl::SubmitJob(const Principal& caller,
                                          const v1::SubmitJobRequest& request,
                                          v1::SubmitJobResponse* response) {
  if (draining_) {
    return wire::WithReason(
        absl::UnavailableError("coordinator is draining; submit to another coordinator"),
        wire::kReasonDraining);
  }
  JobSpec spec;
  if (absl::Status s = ValidateSubmit(request, &spec); !s.ok()) return s;
  Sends sends;
  {
    MutexLock lock(&mu_);
    // A retry of a submission that was accepted (its reply lost to a restart or a broken
    // connection) gets the job the first one created, whatever has changed since.
    if (!request.request_id().empty()) {
      if (JobRecord* existing = jobs_.FindByRequest(caller.name, request.request_id())) {
        response->set_job_id(existing->id);
        FillStatusLocked(*existing, response->mutable_status());
        return absl::OkStatus();
      }
    }
    // The limit counts the stored bytes, never the declared ones: a client that declares 0
    // must not slip a large bundle past --max-bundle-mb.
    int64_t total_bytes = 0;
    for (size_t i = 0; i < spec.files.size(); ++i) {
      const auto blob = blobs_.find(spec.files[i].digest);
      if (blob == blobs_.end() || !BlobVisibleLocked(caller, spec.files[i].digest)) {
        return absl::FailedPreconditionError(absl::StrCat(
            "bundle.files[", i, "] (\"", spec.files[i].path, "\"): digest ",
            spec.files[i].digest.substr(0, 12), "... was not uploaded; call UploadBlob first"));
      }
      if (spec.files[i].size_bytes != blob->second) {
        return absl::InvalidArgumentError(
            absl::StrCat("bundle.files[", i, "].size_bytes: declared ", spec.files[i].size_bytes,
                         " bytes, the stored file has ", blob->second));
      }
      total_bytes += blob->second;
    }
    if (total_bytes > options_.max_bundle_bytes) {
      return absl::ResourceExhaustedError(
          absl::StrCat("bundle: ", total_bytes, " bytes exceeds the coordinator's limit of ",
                       options_.max_bundle_bytes, " bytes per scene (--max-bundle-mb)"));
    }
    if (jobs_.CountUnfinished() >= options_.max_unfinished_jobs) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "jobs: ", options_.max_unfinished_jobs,
          " queued or running jobs is the coordinator's limit (--max-queued-jobs); retry later"));
    }
    int64_t split = 0;  // Grid tiles cut by earlier costs.
    if (spec.tile_size == 0) {
      int64_t threads = 0;
      for (const auto& [number, worker] : workers_) {
        if (!worker.draining) threads += worker.threads;
      }
      spec.tile_size = AutoTileSize(spec.settings.width, spec.settings.height, threads);
      if (options_.tile_costs) split = PlanTilesLocked(&spec, threads);
    }
    const int64_t tiles_total =
        spec.tile_plan.empty()
            ? TileCount(spec.settings.width, spec.settings.height, spec.tile_size)
            : int64_t(spec.tile_plan.size());
    const int64_t memory = JobMemoryBytes(spec, tiles_total);
    constexpr int64_t kMiB = int64_t(1) << 20;
    if (memory > options_.memory_budget_bytes - memory_reserved_) {
      stats_.set_jobs_refused_memory(stats_.jobs_refused_memory() + 1);
      const bool never = memory > options_.memory_budget_bytes;
      return absl::ResourceExhaustedError(absl::StrCat(
          "memory: the job needs ", (memory + kMiB - 1) / kMiB, " MiB of coordinator memory (",
          tiles_total, " tiles, ", spec.settings.width, "-pixel bands), ",
          never ? "more than the whole"
                : absl::StrCat((options_.memory_budget_bytes - memory_reserved_) / kMiB,
                               " MiB left of the"),
          " memory budget of ", options_.memory_budget_bytes / kMiB, " MiB (--memory-budget-mb)",
          never ? "; use larger tiles or a larger budget" : "; retry later"));
    }
    const absl::Time now = options_.clock();
    // The big allocation comes first, so that running out of memory leaves nothing behind.
    std::vector<TileRect> tiles = JobTiles(spec);
    JobRecord record = jobs_.NewRecord(std::move(spec), tiles_total, now);
    record.owner = caller.name;
    record.request_id = request.request_id();
    // Stored before anything in memory changes: a job is accepted once it is durable, and a
    // store that refuses it leaves nothing behind.
    absl::StatusOr<uint64_t> number = store_->InsertJob(record);
    if (!number.ok()) {
      spdlog::error("event=store_error op=insert_job error=\"{}\"",
                    std::string(number.status().message()));
      if (number.status().code() == absl::StatusCode::kAlreadyExists) return number.status();
      return absl::Status(number.status().code() == absl::StatusCode::kResourceExhausted
                              ? absl::StatusCode::kResourceExhausted
                              : absl::StatusCode::kUnavailable,
                          absl::StrCat("job store: ", number.status().message()));
    }
    record.number = *number;
    JobRecord& job = jobs_.Insert(std::move(record));
    memory_reserved_ += memory;
    scheduler_.AddJob(job.number, job.spec.priority, std::move(tiles));
    if (options_.tile_costs &&
        TileCostGrid::Fits(job.spec.settings.width, job.spec.settings.height)) {
      cost_recorders_.try_emplace(job.number, job.spec.settings.width, job.spec.settings.height);
    }
    stats_.set_jobs_submitted(stats_.jobs_submitted() + 1);
    spdlog::info(
        "event=job_submitted job={} owner={} scene={} size={}x{} spp={} depth={} tile={} "
        "tiles={} tiles_planned={} split={} priority={} tile_precision={} bundle={} "
        "memory_bytes={}",
        job.id, job.owner, job.spec.scene_path, job.spec.settings.width, job.spec.settings.height,
        job.spec.settings.spp, job.spec.settings.max_depth, job.spec.tile_size, job.tiles_total,
        job.spec.tile_plan.empty() ? "grid" : "costs", split, job.spec.priority,
        TilePrecisionName(job.spec.tile_precision), job.spec.bundle_digest.substr(0, 12), memory);
    PumpLocked(now, &sends);
    response->set_job_id(job.id);
    FillStatusLocked(job, response->mutable_status());
  }
  sends.Flush();
  return absl::OkStatus();
}

std::vector<TileRect> Coordinator::Impl::JobTiles(const JobSpec& spec) {
  if (!spec.tile_plan.empty()) return spec.tile_plan;
  return OrderTilesCenterOut(spec.settings.width, spec.settings.height, spec.tile_size);
}

std::string Coordinator::Impl::TilesDamage(const JobRecord& job) {
  const int width = job.spec.settings.width, height = job.spec.settings.height;
  const std::vector<TileRect>& plan = job.spec.tile_plan;
  if (plan.empty()) {
    return TileCount(width, height, job.spec.tile_size) == job.tiles_total
               ? ""
               : "the stored tile count does not match the job's size";
  }
  if (int64_t(plan.size()) != job.tiles_total) {
    return "the stored tile plan does not match the stored tile count";
  }
  // Overlaps would also show when the image is assembled (BandAssembler), but then only after
  // the whole job was rendered again.
  int64_t pixels = 0;
  for (const TileRect& t : plan) {
    if (t.empty() || t.x0 < 0 || t.y0 < 0 || t.x1 > width || t.y1 > height ||
        t.y0 / job.spec.tile_size != (t.y1 - 1) / job.spec.tile_size) {
      return absl::StrCat("the stored tile plan has a tile [", t.x0, ",", t.x1, ") x [", t.y0, ",",
                          t.y1, ") outside the image or across a band of ", job.spec.tile_size,
                          " rows");
    }
    pixels += t.pixel_count();
  }
  if (pixels != int64_t(width) * height) {
    return absl::StrCat("the stored tile plan covers ", pixels, " pixels of ",
                        int64_t(width) * height);
  }
  return "";
}

int64_t Coordinator::Impl::PlanTilesLocked(JobSpec* spec, int64_t threads) {
  const int width = spec->settings.width, height = spec->settings.height;
  const TileCostGrid* costs =
      tile_costs_.Find(TileCostCache::Key(spec->bundle_digest, spec->scene_path, width, height));
  if (costs == nullptr) return 0;
  TilePlan plan = PlanTilesByCost(width, height, spec->tile_size, threads, *costs);
  // Quarters of 8 px and more always fit the tile limits SubmitJob checked for the grid, but
  // not always the tile count; the plain grid is then the job's tiles.
  if (int64_t(plan.tiles.size()) > options_.max_tiles_per_job) return 0;
  spec->tile_plan = std::move(plan.tiles);
  return plan.split;
}

void Coordinator::Impl::RecordTileCostLocked(const JobRecord& job, const TileRect& rect,
                                             int64_t render_micros) {
  auto recorder = cost_recorders_.find(job.number);
  if (recorder == cost_recorders_.end()) return;
  recorder->second.Record(rect, double(render_micros) * 1e-6);
  if (job.tiles_done < job.tiles_total) return;
  tile_costs_.Put(TileCostCache::Key(job.spec.bundle_digest, job.spec.scene_path,
                                     job.spec.settings.width, job.spec.settings.height),
                  std::move(recorder->second));
  cost_recorders_.erase(recorder);
}

int64_t Coordinator::Impl::JobMemoryBytes(const JobSpec& spec, int64_t tiles) const {
  // Measured shape of the scheduler's per-tile state (rectangle, done and queued flags, queue
  // entry, plus slack for the outstanding map), the band the finisher fills when the job's image
  // is assembled, one decoded tile, and the record itself.
  constexpr int64_t kSchedulerBytesPerTile = 48;
  constexpr int64_t kRecordBytes = 16 << 10;
  const int64_t tile_pixels = int64_t(std::min(spec.tile_size, spec.settings.width)) *
                              std::min(spec.tile_size, spec.settings.height);
  // A plan is held twice (the record, the scheduler); the cost grid only while the job runs.
  const int64_t plan_bytes = int64_t(spec.tile_plan.size() * sizeof(TileRect)) * 2;
  const int64_t cost_bytes =
      options_.tile_costs ? TileCostGrid::RecordingBytes(spec.settings.width, spec.settings.height)
                          : 0;
  return kRecordBytes + tiles * kSchedulerBytesPerTile + plan_bytes + cost_bytes +
         BandAssembler::BandBytes(spec.settings.width, spec.settings.height, spec.tile_size) +
         tile_pixels * 4 * int64_t(sizeof(float));
}

void Coordinator::Impl::PersistLocked(const JobRecord& job) {
  if (absl::Status s = store_->UpdateJob(job); !s.ok()) {
    spdlog::error("event=store_error op=update_job job={} error=\"{}\"", job.id,
                  std::string(s.message()));
  }
}

void Coordinator::Impl::FillStatusLocked(const JobRecord& job, v1::JobStatus* st) {
  const absl::Time now = options_.clock();
  st->set_job_id(job.id);
  st->set_state(wire::ToProto(job.state));
  st->set_error(job.error);
  *st->mutable_settings() = wire::ToProto(job.spec.settings);
  st->set_tile_size(job.spec.tile_size);
  st->set_priority(job.spec.priority);
  st->set_format(wire::ToProto(job.spec.format));
  st->set_tile_precision(wire::ToProto(job.spec.tile_precision));
  st->set_bundle_digest(job.spec.bundle_digest);
  st->set_scene_path(job.spec.scene_path);
  st->set_label(job.spec.label);
  st->set_owner(job.owner);
  st->set_tiles_total(job.tiles_total);
  st->set_tiles_done(job.tiles_done);
  st->set_tiles_in_flight(scheduler_.TilesInFlight(job.number));
  for (const auto& [worker, tiles] : job.worker_tiles) {
    auto* wt = st->add_worker_tiles();
    wt->set_worker_id(worker);
    wt->set_tiles(tiles);
  }
  *st->mutable_rays() = wire::ToProto(job.rays);
  *st->mutable_create_time() = wire::ToProto(job.create_time);
  if (job.start_time != absl::InfinitePast()) {
    *st->mutable_start_time() = wire::ToProto(job.start_time);
    const absl::Time until = job.end_time != absl::InfinitePast() ? job.end_time : now;
    const double secs = absl::ToDoubleSeconds(until - job.start_time);
    if (secs > 0) st->set_rays_per_second(double(job.rays.total_rays()) / secs);
    if (job.state == JobState::kRunning && job.tiles_done > 0 && secs > 0) {
      const double remaining = double(job.tiles_total - job.tiles_done) / job.tiles_done * secs;
      *st->mutable_eta() = wire::ToProto(absl::Seconds(remaining));
    }
  }
  if (job.end_time != absl::InfinitePast()) *st->mutable_end_time() = wire::ToProto(job.end_time);
  st->set_queue_position(-1);
  if (job.state == JobState::kQueued) {
    const auto queued = scheduler_.QueuedJobs();
    auto it = std::find(queued.begin(), queued.end(), job.number);
    if (it != queued.end()) st->set_queue_position(int32_t(it - queued.begin()));
  }
  st->set_image_size_bytes(job.image_size_bytes);
}

JobRecord* Coordinator::Impl::FindVisibleLocked(const Principal& caller, std::string_view job_id) {
  JobRecord* job = jobs_.Find(job_id);
  if (job == nullptr || (!caller.sees_every_job() && job->owner != caller.name)) return nullptr;
  return job;
}

absl::StatusOr<JobRecord*> Coordinator::Impl::FindChangeableLocked(const Principal& caller,
                                                                   std::string_view job_id,
                                                                   std::string_view doing) {
  JobRecord* job = FindVisibleLocked(caller, job_id);
  if (job == nullptr)
    return absl::NotFoundError(absl::StrCat("job_id: no job \"", std::string(job_id), "\""));
  if (caller.read_only()) {
    return absl::PermissionDeniedError(absl::StrCat("job_id: user \"", caller.name,
                                                    "\" is a viewer and may not ",
                                                    std::string(doing), " ", job->id));
  }
  return job;
}

absl::Status Coordinator::Impl::GetJob(const Principal& caller, const v1::GetJobRequest& request,
                                       v1::GetJobResponse* response) {
  MutexLock lock(&mu_);
  JobRecord* job = FindVisibleLocked(caller, request.job_id());
  if (job == nullptr) {
    return absl::NotFoundError(absl::StrCat("job_id: no job \"", request.job_id(), "\""));
  }
  FillStatusLocked(*job, response->mutable_status());
  return absl::OkStatus();
}

namespace {

// Page tokens name the first job number of the next page and the state filter they were issued
// for; a token used with another filter, or not made here, is refused rather than guessed at.
std::string PageToken(uint64_t below, uint32_t state_mask) {
  return absl::WebSafeBase64Escape(absl::StrCat("jobs:", below, ":", state_mask));
}

bool ParsePageToken(const std::string& token, uint32_t state_mask, uint64_t* below) {
  std::string text;
  if (!absl::WebSafeBase64Unescape(token, &text)) return false;
  std::vector<std::string> parts = absl::StrSplit(text, ':');
  uint32_t mask = 0;
  return parts.size() == 3 && parts[0] == "jobs" && absl::SimpleAtoi(parts[1], below) &&
         absl::SimpleAtoi(parts[2], &mask) && mask == state_mask && *below > 0;
}

}  // namespace

absl::Status Coordinator::Impl::ListJobs(const Principal& caller,
                                         const v1::ListJobsRequest& request,
                                         v1::ListJobsResponse* response) {
  uint32_t state_mask = 0;
  for (int state : request.states()) {
    if (state < 0 || state >= 32) {
      return absl::InvalidArgumentError(absl::StrCat("states: ", state, " is not a JobState"));
    }
    state_mask |= uint32_t(1) << state;
  }
  if (request.page_size() < 0 || request.page_size() > 1000) {
    return absl::InvalidArgumentError("page_size: must be in [0, 1000] (0: 100)");
  }
  const int page_size = request.page_size() == 0 ? 100 : request.page_size();
  uint64_t below = std::numeric_limits<uint64_t>::max();
  if (!request.page_token().empty() && !ParsePageToken(request.page_token(), state_mask, &below)) {
    return absl::InvalidArgumentError(
        "page_token: not a next_page_token of ListJobs with the same states");
  }
  MutexLock lock(&mu_);
  std::vector<const JobRecord*> page;
  jobs_.VisitNewestFirst(below, [&](const JobRecord& job) {
    if (state_mask != 0 && (state_mask & (uint32_t(1) << wire::ToProto(job.state))) == 0) {
      return true;
    }
    if (!caller.sees_every_job() && job.owner != caller.name) return true;
    if (int(page.size()) == page_size) {
      // One more matches: the next page starts with it.
      response->set_next_page_token(PageToken(job.number + 1, state_mask));
      return false;
    }
    page.push_back(&job);
    return true;
  });
  for (const JobRecord* job : page) FillStatusLocked(*job, response->add_jobs());
  return absl::OkStatus();
}

void Coordinator::Impl::EndJobLocked(JobRecord& job, JobState to, std::string error, Sends* sends) {
  const absl::Time now = options_.clock();
  if (!jobs_.Transition(job, to, now, std::move(error)).ok()) return;
  memory_reserved_ -= JobMemoryBytes(job.spec, job.tiles_total);
  // Only an unfinished job is resumed from its plan; a retained one would hold it for nothing
  // (16 bytes a tile), in memory and in the store.
  job.spec.tile_plan = {};
  PersistLocked(job);
  scheduler_.RemoveJob(job.number);
  cost_recorders_.erase(job.number);
  // Its tiles are of no more use (a COMPLETED job's are in its image); the finisher drops them.
  to_purge_.push_back({job.number, false, {}});
  // Every worker that saw the job drops what it still holds of it and forgets it.
  for (auto& [n, worker] : workers_) {
    if (worker.known_jobs.erase(job.number) == 0) continue;
    v1::AttachResponse msg;
    msg.mutable_cancel()->add_job_ids(job.id);
    SendLocked(worker, std::move(msg), sends);
  }
  cv_.SignalAll();
  if (tile_trace_ != nullptr) {
    tile_trace_->RecordJobEnd({.job_id = job.id,
                               .state = JobStateName(job.state),
                               .created = job.create_time,
                               .started = job.start_time,
                               .ended = job.end_time,
                               .tiles_total = job.tiles_total,
                               .tiles_done = job.tiles_done,
                               .width = job.spec.settings.width,
                               .height = job.spec.settings.height,
                               .tile_size = job.spec.tile_size});
  }
  spdlog::info(
      "event=job_ended job={} state={} tiles_done={}/{} seconds={:.3f} rays={} error=\"{}\"",
      job.id, JobStateName(job.state), job.tiles_done, job.tiles_total,
      absl::ToDoubleSeconds(job.end_time - job.start_time), job.rays.total_rays(), job.error);
}

absl::Status Coordinator::Impl::CancelJob(const Principal& caller,
                                          const v1::CancelJobRequest& request,
                                          v1::CancelJobResponse* response) {
  Sends sends;
  {
    MutexLock lock(&mu_);
    absl::StatusOr<JobRecord*> found = FindChangeableLocked(caller, request.job_id(), "cancel");
    if (!found.ok()) return found.status();
    JobRecord* job = *found;
    if (absl::Status s = CheckTransition(job->state, JobState::kCancelled); !s.ok()) {
      return absl::FailedPreconditionError(absl::StrCat("job_id: ", job->id, " ", s.message()));
    }
    EndJobLocked(*job, JobState::kCancelled, "", &sends);
    PumpLocked(options_.clock(), &sends);  // Its workers take other jobs' tiles.
    FillStatusLocked(*job, response->mutable_status());
  }
  sends.Flush();
  return absl::OkStatus();
}

absl::Status Coordinator::Impl::SetJobPriority(const Principal& caller,
                                               const v1::SetJobPriorityRequest& request,
                                               v1::SetJobPriorityResponse* response) {
  if (request.priority() < kMinPriority || request.priority() > kMaxPriority) {
    return absl::InvalidArgumentError(
        absl::StrCat("priority: must be in [", kMinPriority, ", ", kMaxPriority, "]"));
  }
  Sends sends;
  {
    MutexLock lock(&mu_);
    absl::StatusOr<JobRecord*> found =
        FindChangeableLocked(caller, request.job_id(), "change the priority of");
    if (!found.ok()) return found.status();
    JobRecord* job = *found;
    if (IsTerminal(job->state)) {
      return absl::FailedPreconditionError(absl::StrCat("job_id: ", job->id, " is ",
                                                        JobStateName(job->state),
                                                        "; only a job that has not ended has a "
                                                        "priority to change"));
    }
    job->spec.priority = request.priority();
    scheduler_.SetPriority(job->number, request.priority());
    PersistLocked(*job);
    PumpLocked(options_.clock(), &sends);  // Idle workers may now take this job's tiles.
    FillStatusLocked(*job, response->mutable_status());
  }
  sends.Flush();
  return absl::OkStatus();
}

absl::StatusOr<fs::path> Coordinator::Impl::ImagePath(const Principal& caller,
                                                      const std::string& job_id,
                                                      v1::ImageFormat* format) {
  MutexLock lock(&mu_);
  JobRecord* job = FindVisibleLocked(caller, job_id);
  if (job == nullptr) return absl::NotFoundError(absl::StrCat("job_id: no job \"", job_id, "\""));
  if (job->state != JobState::kCompleted) {
    return absl::FailedPreconditionError(absl::StrCat("job_id: ", job->id, " is ",
                                                      JobStateName(job->state),
                                                      "; the image exists once it is COMPLETED"));
  }
  *format = wire::ToProto(job->spec.format);
  return fs::path(job->image_path);
}

absl::Status Coordinator::Impl::ListWorkers(v1::ListWorkersResponse* response) {
  MutexLock lock(&mu_);
  // Which scene each cached bundle is, from the newest job that rendered it.
  std::map<std::string, std::string> scene_of;
  for (const auto& [n, worker] : workers_) {
    for (const std::string& digest : worker.cached_bundles) scene_of.emplace(digest, "");
  }
  size_t named = 0;
  if (!scene_of.empty()) {
    jobs_.VisitNewestFirst(std::numeric_limits<uint64_t>::max(), [&](const JobRecord& job) {
      auto it = scene_of.find(job.spec.bundle_digest);
      if (it != scene_of.end() && it->second.empty()) {
        it->second = absl::StrCat(job.spec.scene_path, "@", job.spec.bundle_digest.substr(0, 12));
        ++named;
      }
      return named < scene_of.size();
    });
  }
  for (const auto& [n, worker] : workers_) {
    auto* w = response->add_workers();
    w->set_worker_id(worker.id);
    w->set_name(worker.name);
    w->set_peer(worker.conn->peer());
    w->set_threads(worker.threads);
    w->set_state(worker.draining ? v1::WORKER_STATE_DRAINING : v1::WORKER_STATE_ACTIVE);
    w->set_tiles_in_flight(scheduler_.InFlight(n));
    w->set_window(scheduler_.Window(n));
    w->set_tiles_credited(worker.tiles_credited);
    *w->mutable_counters() = worker.counters;
    for (const std::string& digest : worker.cached_bundles) {
      const std::string& scene = scene_of[digest];
      w->add_cached_scenes(scene.empty() ? digest : scene);
    }
    *w->mutable_connect_time() = wire::ToProto(worker.connect_time);
    *w->mutable_last_seen_time() = wire::ToProto(worker.last_seen);
  }
  *response->mutable_stats() = StatsLocked();
  return absl::OkStatus();
}

// ---- Watchers -----------------------------------------------------------------------------

bool Coordinator::Impl::HasJob(const Principal& caller, const std::string& job_id,
                               JobNumber* number) {
  MutexLock lock(&mu_);
  JobRecord* job = FindVisibleLocked(caller, job_id);
  if (job != nullptr) *number = job->number;
  return job != nullptr;
}

absl::Status Coordinator::Impl::AddWatcher(std::shared_ptr<Watcher> watcher) {
  MutexLock lock(&mu_);
  if (stopping_) return absl::UnavailableError("coordinator is shutting down");
  const JobNumber job = watcher->job;
  watchers_.emplace(job, WatcherEntry{std::move(watcher)});
  return absl::OkStatus();
}

void Coordinator::Impl::RemoveWatcher(const Watcher* watcher) {
  std::shared_ptr<Watcher> last;  // Released after mu_, in case it is the last reference.
  MutexLock lock(&mu_);
  auto [begin, end] = watchers_.equal_range(watcher->job);
  for (auto it = begin; it != end; ++it) {
    if (it->second.watcher.get() == watcher) {
      last = std::move(it->second.watcher);
      watchers_.erase(it);
      return;
    }
  }
}

}  // namespace tilecast::server
