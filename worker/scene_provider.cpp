#include "worker/scene_provider.h"

#include <spdlog/spdlog.h>

#include <fstream>
#include <system_error>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"
#include "common/rpc/channel.h"
#include "common/rpc/digest.h"
#include "common/types/bundle_path.h"
#include "common/wire/wire.h"
#include "worker/core/render.h"
#include "worker/core/render_scene.h"
#include "worker/scene/scene_loader.h"

namespace tilecast::worker {
namespace {

namespace fs = std::filesystem;

// The coordinator validated the bundle, but the channel is plaintext and anyone can pretend to
// be a coordinator: every name that becomes a path in the cache is checked again here, before
// anything is fetched or written.
absl::Status CheckJobBundle(const std::string& bundle_digest, const v1::SceneBundle& bundle) {
  if (!rpc::IsHexDigest(bundle_digest)) {
    return absl::InvalidArgumentError("JobSpec.bundle_digest: not a lowercase hex SHA-256");
  }
  bool scene_listed = false;
  for (int i = 0; i < bundle.files_size(); ++i) {
    const v1::BundleFile& f = bundle.files(i);
    const std::string field = absl::StrCat("JobSpec.bundle.files[", i, "]");
    if (absl::Status path = CheckBundlePath(f.path()); !path.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".path: ", path.message()));
    }
    if (!rpc::IsHexDigest(f.digest())) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".digest: not a lowercase hex SHA-256"));
    }
    if (f.size_bytes() < 0) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".size_bytes: must be >= 0"));
    }
    scene_listed = scene_listed || f.path() == bundle.scene_path();
  }
  if (!scene_listed) {
    return absl::InvalidArgumentError(absl::StrCat("JobSpec.bundle.scene_path: \"",
                                                   absl::CEscape(std::string(bundle.scene_path())),
                                                   "\" is not one of bundle.files"));
  }
  // The digest names the cache folder the files are laid out in: one that does not match the
  // files would mix two bundles' files in one folder.
  if (rpc::BundleDigest(bundle) != bundle_digest) {
    return absl::InvalidArgumentError("JobSpec.bundle_digest: does not match bundle.files");
  }
  return absl::OkStatus();
}

int64_t GeometryBytes(const SceneDesc& desc) {
  int64_t bytes = 0;
  for (const auto& mesh : desc.meshes) {
    bytes += int64_t(mesh->positions.size() + mesh->normals.size()) * 12 +
             int64_t(mesh->triangles.size()) * 12 + int64_t(mesh->triangle_materials.size()) * 4;
  }
  return bytes + int64_t(desc.spheres.size()) * int64_t(sizeof(SphereDesc));
}

}  // namespace

SceneProvider::SceneProvider(SceneCache* cache, BuildFunction build, int threads,
                             DoneCallback on_done)
    : cache_(cache), build_(std::move(build)), on_done_(std::move(on_done)) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { BuildLoop(); });
}

SceneProvider::~SceneProvider() { Stop(); }

void SceneProvider::Request(SceneRequest request) {
  MutexLock lock(&mu_);
  queue_.push_back(std::move(request));
}

void SceneProvider::Stop() {
  {
    MutexLock lock(&mu_);
    stopping_ = true;
    queue_.clear();
  }
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

void SceneProvider::BuildLoop() {
  while (true) {
    SceneRequest request;
    {
      MutexLock lock(&mu_);
      mu_.Await(absl::Condition(this, &SceneProvider::HasWorkOrStopping));
      if (stopping_) return;
      request = std::move(queue_.front());
      queue_.pop_front();
    }
    bool hit = false;
    absl::StatusOr<std::shared_ptr<const RenderScene>> scene = cache_->Get(
        request.digest, [&] { return build_(request); }, &hit);
    on_done_(request.ticket, std::move(scene), !hit);
  }
}

absl::Status BundleSceneBuilder::FetchFile(const v1::BundleFile& file, const fs::path& dest) {
  std::error_code ec;
  if (fs::exists(dest, ec)) return absl::OkStatus();  // Verified when it was stored.
  const fs::path temp = dest.string() + absl::StrCat(".part", ++file_seq_);
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(rpc_timeout_));
  v1::FetchBlobRequest request;
  request.set_digest(file.digest());
  auto reader = stub_->FetchBlob(&context, request);
  std::ofstream out(temp, std::ios::binary | std::ios::trunc);
  rpc::Sha256 hash;
  v1::FetchBlobResponse chunk;
  int64_t received = 0;
  bool oversized = false;
  while (reader->Read(&chunk)) {
    // More bytes than declared: stop at once, so a sender cannot fill the disk.
    if (int64_t(chunk.data().size()) > file.size_bytes() - received) {
      oversized = true;
      context.TryCancel();
      break;
    }
    out.write(chunk.data().data(), std::streamsize(chunk.data().size()));
    hash.Update(chunk.data().data(), chunk.data().size());
    received += int64_t(chunk.data().size());
  }
  out.close();
  grpc::Status status = reader->Finish();
  const std::string digest = hash.HexDigest();
  if (oversized || !status.ok() || !out || received != file.size_bytes() ||
      digest != file.digest()) {
    fs::remove(temp, ec);
    if (oversized || (status.ok() && received != file.size_bytes())) {
      return absl::DataLossError(absl::StrCat(
          "fetching \"", file.path(), "\": received ",
          oversized ? absl::StrCat("more than ", file.size_bytes()) : std::to_string(received),
          " bytes, size_bytes is ", file.size_bytes()));
    }
    if (!status.ok()) {
      return absl::Status(wire::FromGrpcStatus(status).code(),
                          absl::StrCat("fetching \"", file.path(),
                                       "\" from the coordinator: ", status.error_message()));
    }
    return absl::DataLossError(absl::StrCat("fetching \"", file.path(), "\": digest mismatch"));
  }
  fs::rename(temp, dest, ec);
  if (ec) return absl::InternalError(absl::StrCat("storing \"", file.path(), "\": ", ec.message()));
  ++files_fetched_;
  bytes_fetched_ += received;
  return absl::OkStatus();
}

absl::StatusOr<SceneCache::Built> BundleSceneBuilder::Build(const SceneRequest& request) {
  const absl::Time start = absl::Now();
  if (absl::Status s = CheckJobBundle(request.digest, request.bundle); !s.ok()) return s;
  const fs::path dir = cache_dir_ / "bundles" / request.digest;
  std::error_code ec;
  for (const v1::BundleFile& f : request.bundle.files()) {
    const fs::path stored = cache_dir_ / "files" / f.digest();
    if (absl::Status s = FetchFile(f, stored); !s.ok()) return s;
    const fs::path placed = dir / f.path();
    fs::create_directories(placed.parent_path(), ec);
    if (!fs::exists(placed, ec)) {
      fs::create_hard_link(stored, placed, ec);
      if (ec) fs::copy_file(stored, placed, fs::copy_options::overwrite_existing, ec);
      if (ec) {
        return absl::InternalError(absl::StrCat("placing \"", f.path(), "\": ", ec.message()));
      }
    }
  }
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(dir / request.bundle.scene_path());
  if (!desc.ok()) return desc.status();
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(*desc);
  if (!scene.ok()) return scene.status();
  SceneCache::Built built{*scene, GeometryBytes(*desc) + (*scene)->bvh_bytes()};
  spdlog::info("event=scene_built bundle={} scene={} seconds={:.3f} bytes={}",
               request.digest.substr(0, 12), request.bundle.scene_path(),
               absl::ToDoubleSeconds(absl::Now() - start), built.bytes);
  return built;
}

}  // namespace tilecast::worker
