#include "proto/rpc_util.h"

#include <openssl/evp.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <vector>

#include "absl/strings/str_cat.h"

namespace tilecast::rpc {

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

void ConfigureServer(grpc::ServerBuilder& builder, const KeepaliveOptions& keepalive) {
  builder.SetMaxReceiveMessageSize(kMaxMessageBytes);
  builder.SetMaxSendMessageSize(kMaxMessageBytes);
  // Keepalive: ping idle connections so a vanished worker or client is noticed, and accept the
  // clients' pings (same values on both sides, see MakeChannel).
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS,
                             int(absl::ToInt64Milliseconds(keepalive.time)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                             int(absl::ToInt64Milliseconds(keepalive.timeout)));
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS,
                             int(absl::ToInt64Milliseconds(keepalive.time) / 2));
}

grpc::ChannelArguments ChannelArgumentsFor(const KeepaliveOptions& keepalive) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxMessageBytes);
  args.SetMaxSendMessageSize(kMaxMessageBytes);
  args.SetInt(GRPC_ARG_KEEPALIVE_TIME_MS, int(absl::ToInt64Milliseconds(keepalive.time)));
  args.SetInt(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, int(absl::ToInt64Milliseconds(keepalive.timeout)));
  args.SetInt(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  args.SetInt(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  // Reconnect quickly after a coordinator restart (the default backoff grows to 2 minutes).
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 2000);
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 200);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 200);
  return args;
}

std::shared_ptr<grpc::Channel> MakeChannel(const std::string& address,
                                           const KeepaliveOptions& keepalive) {
  return grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(),
                                   ChannelArgumentsFor(keepalive));
}

std::chrono::system_clock::time_point DeadlineAfter(absl::Duration timeout) {
  return std::chrono::system_clock::now() + absl::ToChronoMilliseconds(timeout);
}

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  EVP_DigestInit_ex(static_cast<EVP_MD_CTX*>(ctx_), EVP_sha256(), nullptr);
}
Sha256::~Sha256() { EVP_MD_CTX_free(static_cast<EVP_MD_CTX*>(ctx_)); }
void Sha256::Update(const void* data, size_t size) {
  EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), data, size);
}
std::string Sha256::HexDigest() {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(static_cast<EVP_MD_CTX*>(ctx_), md, &len);
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out.push_back(kHex[md[i] >> 4]);
    out.push_back(kHex[md[i] & 15]);
  }
  return out;
}

std::string Sha256Hex(std::string_view bytes) {
  Sha256 h;
  h.Update(bytes.data(), bytes.size());
  return h.HexDigest();
}

absl::StatusOr<std::string> Sha256File(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return absl::NotFoundError(absl::StrCat("\"", path.string(), "\": cannot open"));
  Sha256 h;
  std::vector<char> buf(1 << 20);
  while (in) {
    in.read(buf.data(), std::streamsize(buf.size()));
    h.Update(buf.data(), size_t(in.gcount()));
  }
  if (in.bad()) return absl::DataLossError(absl::StrCat("\"", path.string(), "\": read error"));
  return h.HexDigest();
}

bool IsHexDigest(std::string_view digest) {
  return digest.size() == 64 && std::all_of(digest.begin(), digest.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

std::string BundleDigest(const v1::SceneBundle& bundle) {
  std::vector<const v1::BundleFile*> files;
  for (const auto& f : bundle.files()) files.push_back(&f);
  std::sort(files.begin(), files.end(),
            [](const auto* a, const auto* b) { return a->path() < b->path(); });
  Sha256 h;
  const std::string head = bundle.scene_path() + "\n";
  h.Update(head.data(), head.size());
  for (const auto* f : files) {
    std::string line = f->path();
    line.push_back('\0');
    line += f->digest();
    line.push_back('\0');
    line += std::to_string(f->size_bytes()) + "\n";
    h.Update(line.data(), line.size());
  }
  return h.HexDigest();
}

TileRect FromProto(const v1::PixelRect& r) { return TileRect{r.x0(), r.y0(), r.x1(), r.y1()}; }

v1::PixelRect ToProto(const TileRect& rect) {
  v1::PixelRect r;
  r.set_x0(rect.x0);
  r.set_y0(rect.y0);
  r.set_x1(rect.x1);
  r.set_y1(rect.y1);
  return r;
}

void ToProto(const RenderStats& stats, v1::RayStats* out) {
  out->set_primary_rays(stats.primary_rays);
  out->set_shadow_rays(stats.shadow_rays);
  out->set_secondary_rays(stats.secondary_rays);
  out->set_clamped_samples(stats.clamped_samples);
}

RenderStats FromProto(const v1::RayStats& s) {
  RenderStats r;
  r.primary_rays = s.primary_rays();
  r.shadow_rays = s.shadow_rays();
  r.secondary_rays = s.secondary_rays();
  r.clamped_samples = s.clamped_samples();
  return r;
}

v1::TilePrecision ToProto(TilePrecision precision) {
  return precision == TilePrecision::kFloat16 ? v1::TILE_PRECISION_FLOAT16
                                              : v1::TILE_PRECISION_FLOAT32;
}

absl::StatusOr<TilePrecision> TilePrecisionFromProto(v1::TilePrecision precision,
                                                     std::string_view field) {
  switch (precision) {
    case v1::TILE_PRECISION_UNSPECIFIED:
    case v1::TILE_PRECISION_FLOAT32:
      return TilePrecision::kFloat32;
    case v1::TILE_PRECISION_FLOAT16:
      return TilePrecision::kFloat16;
    default:
      return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": ", int(precision),
                                                     " is not a TilePrecision (0 or 1: FLOAT32, "
                                                     "2: FLOAT16)"));
  }
}

void SetupLogging(const std::string& component, const std::string& level) {
  auto logger = std::make_shared<spdlog::logger>(component,
                                                 std::make_shared<spdlog::sinks::stderr_sink_mt>());
  logger->set_pattern("ts=%Y-%m-%dT%H:%M:%S.%e level=%l comp=%n %v");
  logger->set_level(spdlog::level::from_str(level));
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

}  // namespace tilecast::rpc
