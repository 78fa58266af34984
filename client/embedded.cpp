#include "client/embedded.h"

#include "server/coordinator.h"
#include "worker/worker.h"

namespace tilecast::client {

struct EmbeddedService::Parts {
  std::unique_ptr<server::Coordinator> coordinator;
  std::unique_ptr<worker::Worker> worker;
};

absl::StatusOr<std::unique_ptr<EmbeddedService>> EmbeddedService::Start(
    int threads, const std::filesystem::path& data_dir, const std::string& listen,
    const std::string& web_listen) {
  auto parts = std::make_unique<Parts>();
  server::CoordinatorOptions co;
  // The client and worker reach the coordinator through in-process channels that no other
  // process can open, so by default there is no TCP port and nothing to authenticate.
  // The caller (`tilecast render --listen`) has accepted plaintext and no authentication.
  co.listen = listen;
  co.web_listen = web_listen;
  co.tls.insecure_plaintext = true;
  co.no_auth = true;
  co.data_dir = data_dir;
  auto coordinator = server::Coordinator::Start(co);
  if (!coordinator.ok()) return coordinator.status();
  parts->coordinator = *std::move(coordinator);

  // In-process channels: no loopback socket, no kernel round trip per message (measured in
  // bench/results/service_overhead.md).
  worker::WorkerOptions wo;
  wo.coordinator = "in-process";
  wo.channel = parts->coordinator->InProcessChannel();
  wo.threads = threads;
  wo.name = "embedded";
  auto worker = worker::Worker::Start(wo);
  if (!worker.ok()) return worker.status();
  parts->worker = *std::move(worker);

  std::unique_ptr<EmbeddedService> service(new EmbeddedService(std::move(parts)));
  service->call_.coordinator = "in-process";
  service->call_.channel = service->parts_->coordinator->InProcessChannel();
  return service;
}

EmbeddedService::EmbeddedService(std::unique_ptr<Parts> parts) : parts_(std::move(parts)) {}

int EmbeddedService::web_port() const { return parts_->coordinator->web_port(); }

EmbeddedService::~EmbeddedService() {
  parts_->worker->Drain();  // Idle once the job ended: detaches cleanly at once.
  (void)parts_->worker->Wait();
  parts_->worker.reset();
  parts_->coordinator->Shutdown();
}

}  // namespace tilecast::client
