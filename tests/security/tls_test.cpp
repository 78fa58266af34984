// TLS on every channel, against real processes on 127.0.0.1: the wrong CA and plaintext fail to
// connect; a worker with a join token renders over TLS the same bits as a plaintext farm; under
// mutual TLS on a separate worker listener each API is served only on its own address.
#include <gtest/gtest.h>

#include "client/client.h"
#include "tests/integration/harness.h"
#include "tests/security/secure_farm.h"
#include "tilecast/v1/worker_service.grpc.pb.h"
#include "worker/image/image_io.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

grpc::Status ListJobs(v1::RenderService::Stub& stub) {
  grpc::ClientContext context;
  context.set_deadline(Soon());
  v1::ListJobsResponse out;
  return stub.ListJobs(&context, v1::ListJobsRequest(), &out);
}

grpc::Status FetchBlob(v1::WorkerService::Stub& stub) {
  grpc::ClientContext context;
  context.set_deadline(Soon());
  v1::FetchBlobRequest r;
  r.set_digest(rpc::Sha256Hex("x"));
  auto reader = stub.FetchBlob(&context, r);
  v1::FetchBlobResponse out;
  while (reader->Read(&out)) {
  }
  return reader->Finish();
}

// Renders `scene` on `cluster` through the client library; returns the decoded image.
absl::StatusOr<Image> Render(Cluster& cluster, const rpc::ClientSecurity& security,
                             const fs::path& scene, const fs::path& out) {
  client::CallOptions call;
  call.coordinator = cluster.address();
  call.security = security;
  call.rpc_timeout = absl::Seconds(20);
  call.wait_timeout = absl::Seconds(90);
  client::JobRequest r;
  r.scene = scene;
  r.width = 64;
  r.height = 48;
  r.spp = 2;
  r.tile_size = 16;
  absl::StatusOr<client::Submitted> job = client::Submit(call, r);
  if (!job.ok()) return job.status();
  absl::StatusOr<client::Progress> last = client::Watch(call, job->job_id, nullptr);
  if (!last.ok()) return last.status();
  if (last->state != "COMPLETED") return absl::InternalError(last->state + " " + last->error);
  if (absl::Status s = client::FetchImage(call, job->job_id, out); !s.ok()) return s;
  return ReadImage(out);
}

TEST(Tls, WrongCaAndPlaintextFailToConnect) {
  SecureFarm farm("tls-ca");
  SecureFarm stranger("tls-other-ca");  // Another CA with the same names and tokens.
  Cluster cluster({}, farm.Security());
  ASSERT_TRUE(ListJobs(cluster.stub()).ok()) << cluster.Logs();
  auto wrong_ca = StubFor<v1::RenderService>(cluster.address(), stranger.Client("root"));
  EXPECT_EQ(ListJobs(*wrong_ca).error_code(), grpc::StatusCode::UNAVAILABLE);
  auto plaintext = StubFor<v1::RenderService>(cluster.address(),
                                              rpc::ClientSecurity::Plaintext(farm.token("root")));
  EXPECT_EQ(ListJobs(*plaintext).error_code(), grpc::StatusCode::UNAVAILABLE);
  // A worker that does not trust the coordinator's certificate never attaches.
  cluster.AddWorker(1, {"--tls-ca", stranger.ca.string(), "--reconnect-timeout", "2"});
  EXPECT_FALSE(cluster.WaitForWorkers(1, absl::Seconds(2)));
}

TEST(Tls, JoinTokenWorkerRendersTheSameBitsAsAPlaintextFarm) {
  SecureFarm farm("tls-render");
  Cluster secure({}, farm.Security("alice"));
  secure.AddWorker(2);
  Cluster plain;
  plain.AddWorker(2);
  ASSERT_TRUE(secure.WaitForWorkers(1)) << secure.Logs();
  const fs::path scene = WriteTestScene(secure.dir() / "scene");
  absl::StatusOr<Image> over_tls =
      Render(secure, farm.Client("alice"), scene, secure.dir() / "a.exr");
  ASSERT_TRUE(over_tls.ok()) << over_tls.status() << secure.Logs();
  absl::StatusOr<Image> in_clear =
      Render(plain, rpc::ClientSecurity::Plaintext(), scene, plain.dir() / "b.exr");
  ASSERT_TRUE(in_clear.ok()) << in_clear.status() << plain.Logs();
  EXPECT_EQ(CompareBits(*in_clear, *over_tls), "");
}

TEST(Tls, MutualTlsWorkerOnItsOwnListenerEachApiOnlyOnItsAddress) {
  SecureFarm farm("tls-mtls");
  ClusterSecurity security = farm.Security("alice");
  security.separate_worker_port = true;
  security.coordinator_flags = {"--tls-cert",      farm.server_cert.string(),
                                "--tls-key",       farm.server_key.string(),
                                "--users-file",    farm.users.string(),
                                "--tls-worker-ca", farm.ca.string()};  // No join tokens.
  security.worker_flags = {"--tls-ca",   farm.ca.string(),
                           "--tls-cert", farm.worker_cert.string(),
                           "--tls-key",  farm.worker_key.string()};
  Cluster cluster({}, security);
  ASSERT_NE(cluster.worker_address(), cluster.address());
  cluster.AddWorker(2);
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  const fs::path scene = WriteTestScene(cluster.dir() / "scene");
  absl::StatusOr<Image> image =
      Render(cluster, farm.Client("alice"), scene, cluster.dir() / "a.exr");
  ASSERT_TRUE(image.ok()) << image.status() << cluster.Logs();

  // Without a client certificate the worker listener refuses the TLS handshake.
  auto no_certificate = StubFor<v1::WorkerService>(cluster.worker_address(), farm.Client("worker"));
  EXPECT_EQ(FetchBlob(*no_certificate).error_code(), grpc::StatusCode::UNAVAILABLE);
  // Each API exists only on its own address.
  rpc::ClientSecurity with_certificate = farm.Client("root");
  with_certificate.cert_file = farm.worker_cert;
  with_certificate.key_file = farm.worker_key;
  auto client_api_on_worker_port =
      StubFor<v1::RenderService>(cluster.worker_address(), with_certificate);
  EXPECT_EQ(ListJobs(*client_api_on_worker_port).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  auto worker_api_on_client_port = StubFor<v1::WorkerService>(cluster.address(), with_certificate);
  EXPECT_EQ(FetchBlob(*worker_api_on_client_port).error_code(), grpc::StatusCode::UNIMPLEMENTED);
  // A certificate is a worker credential, never a user's.
  rpc::ClientSecurity certificate_only = with_certificate;
  certificate_only.token.clear();
  auto certificate_as_user = StubFor<v1::RenderService>(cluster.address(), certificate_only);
  EXPECT_EQ(ListJobs(*certificate_as_user).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

}  // namespace
}  // namespace tilecast::testing
