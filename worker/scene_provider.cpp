#include "worker/scene_provider.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>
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
#include "worker/image/texture_images.h"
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

absl::Status BundleSceneBuilder::DiskError(int error, const std::string& doing,
                                           const v1::BundleFile& file, const fs::path& path,
                                           const std::string& progress, bool* out_of_space) const {
  if (error == ENOSPC || error == EDQUOT) {
    *out_of_space = true;
    return absl::ResourceExhaustedError(absl::StrCat(
        "worker cache \"", cache_dir_.string(),
        "\": ", error == ENOSPC ? "no space left on device" : "disk quota exceeded", " ", doing,
        " \"", file.path(), "\"", progress, "; free space or lower --disk-cache-mb"));
  }
  return absl::InternalError(absl::StrCat("worker cache \"", cache_dir_.string(), "\": ", doing,
                                          " \"", file.path(), "\" (", path.string(),
                                          "): ", std::generic_category().message(error)));
}

absl::Status BundleSceneBuilder::FetchFile(const v1::BundleFile& file, const fs::path& dest,
                                           bool* out_of_space) {
  std::error_code ec;
  if (fs::exists(dest, ec)) {
    // Verified when it was stored. A size that changed since (damaged, or edited by hand) is
    // not trusted: the file is fetched again.
    const uintmax_t size = fs::file_size(dest, ec);
    if (!ec && int64_t(size) == file.size_bytes()) return absl::OkStatus();
    spdlog::warn("event=disk_cache_damaged file={} size={} size_bytes={} action=refetch",
                 dest.string(), ec ? -1 : int64_t(size), file.size_bytes());
    disk_.Forget(file.digest());
  }
  if (absl::Status s = disk_.Reserve(file.size_bytes(), file.path()); !s.ok()) return s;
  absl::Status s = Download(file, dest, out_of_space);
  if (!s.ok()) {
    disk_.Unreserve(file.size_bytes());
    return s;
  }
  disk_.Commit(file.digest(), file.size_bytes());
  return absl::OkStatus();
}

absl::Status BundleSceneBuilder::Download(const v1::BundleFile& file, const fs::path& dest,
                                          bool* out_of_space) {
  // Named by process too: a folder shared by mistake (podman plays a Deployment's emptyDir as
  // one volume for every replica) must not have two workers write one temporary file.
  const fs::path temp = dest.string() + absl::StrCat(".part", getpid(), "-", ++file_seq_);
  // POSIX writes, each checked: a failed write must surface as itself (ENOSPC above all), not
  // later as a digest mismatch of a silently short file.
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return DiskError(errno, "creating", file, temp, "", out_of_space);
  grpc::ClientContext context;
  context.set_deadline(rpc::DeadlineAfter(rpc_timeout_));
  v1::FetchBlobRequest request;
  request.set_digest(file.digest());
  auto reader = stub_->FetchBlob(&context, request);
  rpc::Sha256 hash;
  v1::FetchBlobResponse chunk;
  int64_t received = 0;
  bool oversized = false;
  int write_error = 0;
  while (reader->Read(&chunk)) {
    // More bytes than declared: stop at once, so a sender cannot fill the disk.
    if (int64_t(chunk.data().size()) > file.size_bytes() - received) {
      oversized = true;
      context.TryCancel();
      break;
    }
    const char* data = chunk.data().data();
    size_t left = chunk.data().size();
    while (left > 0) {
      const ssize_t n = ::write(fd, data, left);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) {
        write_error = errno;
        break;
      }
      data += n;
      left -= size_t(n);
      received += n;
    }
    if (write_error != 0) {
      context.TryCancel();
      break;
    }
    hash.Update(chunk.data().data(), chunk.data().size());
  }
  // close() reports what a filesystem defers (NFS, quotas): a write error just the same.
  if (::close(fd) != 0 && write_error == 0) write_error = errno;
  grpc::Status status = reader->Finish();
  std::error_code ec;
  if (write_error != 0) {
    fs::remove(temp, ec);
    return DiskError(write_error, "writing", file, temp,
                     absl::StrCat(" (wrote ", received, " of ", file.size_bytes(), " bytes)"),
                     out_of_space);
  }
  const std::string digest = hash.HexDigest();
  if (oversized || !status.ok() || received != file.size_bytes() || digest != file.digest()) {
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
  if (ec) {
    fs::remove(temp, ec);
    return DiskError(ec.value(), "storing", file, dest, "", out_of_space);
  }
  ++files_fetched_;
  bytes_fetched_ += received;
  return absl::OkStatus();
}

absl::Status BundleSceneBuilder::LayOut(const SceneRequest& request, const fs::path& dir,
                                        int64_t* copied_bytes) {
  bool out_of_space = false;  // The message says so; nothing retries a layout.
  for (const v1::BundleFile& f : request.bundle.files()) {
    const fs::path stored = cache_dir_ / "files" / f.digest();
    const fs::path placed = dir / f.path();
    std::error_code ec;
    fs::create_directories(placed.parent_path(), ec);
    if (ec) return DiskError(ec.value(), "placing", f, placed.parent_path(), "", &out_of_space);
    if (fs::exists(placed, ec)) continue;
    fs::create_hard_link(stored, placed, ec);
    if (ec) {
      // No hard links here (some filesystems): a copy, which takes room of its own.
      fs::copy_file(stored, placed, fs::copy_options::overwrite_existing, ec);
      if (!ec) *copied_bytes += DiskCache::OnDisk(f.size_bytes());
    }
    if (ec) return DiskError(ec.value(), "placing", f, placed, "", &out_of_space);
  }
  return absl::OkStatus();
}

absl::StatusOr<SceneCache::Built> BundleSceneBuilder::Build(const SceneRequest& request) {
  const absl::Time start = absl::Now();
  if (absl::Status s = CheckJobBundle(request.digest, request.bundle); !s.ok()) return s;
  const fs::path dir = cache_dir_ / "bundles" / request.digest;
  std::vector<std::string> digests;
  for (const v1::BundleFile& f : request.bundle.files()) digests.push_back(f.digest());
  // From the first download until the scene is loaded, none of the bundle's files may go.
  const DiskCache::Hold hold = disk_.HoldFiles(digests);
  for (const v1::BundleFile& f : request.bundle.files()) {
    const fs::path stored = cache_dir_ / "files" / f.digest();
    bool out_of_space = false;
    absl::Status s = FetchFile(f, stored, &out_of_space);
    // The filesystem filled up before the bound did (other data on it, or a bound larger than
    // the disk): every file no build holds goes, and the download gets one more try.
    if (out_of_space) {
      const int64_t freed = disk_.EvictAllUnheld();
      spdlog::warn("event=disk_cache_full dir={} file={} freed_bytes={} error=\"{}\"",
                   cache_dir_.string(), f.path(), freed, std::string(s.message()));
      if (freed > 0) s = FetchFile(f, stored, &out_of_space);
    }
    if (!s.ok()) return s;
  }
  int64_t copied_bytes = 0;
  if (absl::Status s = LayOut(request, dir, &copied_bytes); !s.ok()) {
    // Half a layout would hold links the disk cache does not know of (bytes it cannot free).
    std::error_code ec;
    fs::remove_all(dir, ec);
    return s;
  }
  disk_.NoteBundle(request.digest, digests, copied_bytes);
  absl::StatusOr<SceneDesc> desc = LoadSceneFile(dir / request.bundle.scene_path());
  if (!desc.ok()) return desc.status();
  // Converted textures are named by their texels, so they outlive the bundle and are shared
  // by every job that uses the same image.
  if (absl::Status s = PrepareImageTextures(&*desc, {cache_dir_ / "textures"}); !s.ok()) return s;
  absl::StatusOr<std::shared_ptr<const RenderScene>> scene = BuildRenderScene(*desc);
  if (!scene.ok()) return scene.status();
  SceneCache::Built built{*scene, GeometryBytes(*desc) + (*scene)->bvh_bytes()};
  spdlog::info("event=scene_built bundle={} scene={} seconds={:.3f} bytes={}",
               request.digest.substr(0, 12), request.bundle.scene_path(),
               absl::ToDoubleSeconds(absl::Now() - start), built.bytes);
  return built;
}

}  // namespace tilecast::worker
