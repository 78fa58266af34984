// Prometheus metrics of real coordinator and worker processes (--metrics-listen): scraped over
// HTTP before and after a job, the text checked line by line and by promtool, the counters
// against the job and the coordinator's own stats; a taken port is a startup error naming the
// flag.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/client.h"
#include "tests/integration/harness.h"

namespace tilecast::testing {
namespace {

namespace fs = std::filesystem;

struct HttpResponse {
  int status = 0;  // 0: no response (error says why).
  std::string body;
  std::string error;
};

// An HTTP/1.0 GET on 127.0.0.1:port, each socket call bounded by 10 s.
HttpResponse HttpGet(int port, const std::string& path) {
  HttpResponse response;
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    response.error = absl::StrCat("socket: ", std::strerror(errno));
    return response;
  }
  const timeval timeout{10, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &timeout, sizeof timeout);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(uint16_t(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const std::string request = absl::StrCat("GET ", path, " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n");
  if (connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0 ||
      send(fd, request.data(), request.size(), MSG_NOSIGNAL) != ssize_t(request.size())) {
    response.error = absl::StrCat("127.0.0.1:", port, ": ", std::strerror(errno));
    close(fd);
    return response;
  }
  std::string raw;
  char buffer[4096];
  for (ssize_t n; (n = recv(fd, buffer, sizeof buffer, 0)) > 0;) raw.append(buffer, size_t(n));
  close(fd);
  const size_t header_end = raw.find("\r\n\r\n");
  if (raw.compare(0, 5, "HTTP/") != 0 || raw.find(' ') == std::string::npos ||
      header_end == std::string::npos) {
    response.error = absl::StrCat("not an HTTP response: \"", raw.substr(0, 200), "\"");
    return response;
  }
  response.status = std::atoi(raw.c_str() + raw.find(' ') + 1);
  response.body = raw.substr(header_end + 4);
  return response;
}

// Every sample of an exposition as "name{labels}" -> value. A line that is neither a comment
// nor `name{labels} value` fails the test.
using Samples = std::map<std::string, double>;

Samples ParseExposition(const std::string& text, const std::string& what) {
  static const std::regex kSample(
      R"(^([a-zA-Z_:][a-zA-Z0-9_:]*(\{([a-zA-Z_][a-zA-Z0-9_]*="[^"]*",?)*\})?) (\S+)$)");
  Samples samples;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::smatch match;
    if (!std::regex_match(line, match, kSample)) {
      ADD_FAILURE() << what << ": not `name{labels} value`: \"" << line << "\"";
      continue;
    }
    char* end = nullptr;
    const std::string value = match[4].str();
    const double parsed = std::strtod(value.c_str(), &end);
    EXPECT_EQ(*end, '\0') << what << ": value of \"" << line << "\"";
    EXPECT_TRUE(samples.emplace(match[1].str(), parsed).second)
        << what << ": sample listed twice: " << line;
  }
  return samples;
}

double Value(const Samples& samples, const std::string& key, const std::string& what) {
  auto it = samples.find(key);
  if (it == samples.end()) {
    ADD_FAILURE() << what << " has no sample " << key;
    return -1;
  }
  return it->second;
}

// Sum over every series of `name`, whatever its labels (0 for no series, as PromQL's
// `sum(...) or vector(0)`).
double SumOf(const Samples& samples, const std::string& name) {
  double sum = 0;
  for (const auto& [key, value] : samples) {
    if (key == name || key.rfind(name + "{", 0) == 0) sum += value;
  }
  return sum;
}

std::string FindOnPath(const std::string& program) {
  const char* path = std::getenv("PATH");
  for (const auto dir : absl::StrSplit(path == nullptr ? "" : path, ':')) {
    const fs::path candidate = fs::path(std::string(dir)) / program;
    if (!dir.empty() && access(candidate.c_str(), X_OK) == 0) return candidate.string();
  }
  return "";
}

// `promtool check metrics` (the Prometheus project's linter) must accept the exposition.
void ExpectPromtoolAccepts(const std::string& text, const fs::path& dir, const std::string& what) {
  const std::string promtool = FindOnPath("promtool");
  if (promtool.empty()) {
    ADD_FAILURE() << "promtool is not on PATH; deploy/install-deps.sh installs it (Debian "
                     "package prometheus)";
    return;
  }
  const fs::path file = dir / "scrape.txt";
  std::ofstream(file) << text;
  FILE* pipe =
      popen(absl::StrCat(promtool, " check metrics < ", file.string(), " 2>&1").c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[1024];
  for (size_t n; (n = fread(buffer, 1, sizeof buffer, pipe)) > 0;) output.append(buffer, n);
  const int status = pclose(pipe);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "promtool check metrics on the " << what << "'s scrape: " << output;
}

// Scrapes GET /metrics, checking the status, the line format and promtool.
Samples Scrape(int port, const fs::path& dir, const std::string& what) {
  const HttpResponse response = HttpGet(port, "/metrics");
  EXPECT_EQ(response.status, 200) << what << ": " << response.error;
  ExpectPromtoolAccepts(response.body, dir, what);
  return ParseExposition(response.body, what);
}

TEST(Metrics, CoordinatorAndWorkerCountAJob) {
  const fs::path dir = MakeTempDir("metrics");
  const fs::path coordinator_port_file = dir / "coordinator.metrics-port";
  const fs::path worker_port_file = dir / "worker.metrics-port";
  Cluster cluster(
      {"--metrics-listen", "127.0.0.1:0", "--metrics-port-file", coordinator_port_file.string()});
  cluster.AddWorker(
      2, {"--metrics-listen", "127.0.0.1:0", "--metrics-port-file", worker_port_file.string()});
  ASSERT_TRUE(cluster.WaitForWorkers(1)) << cluster.Logs();
  // The coordinator writes its metrics port before --port-file, which the cluster waited for.
  const int coordinator_port = std::atoi(ReadPortFile(coordinator_port_file).c_str());
  const int worker_port = std::atoi(ReadPortFile(worker_port_file).c_str());
  ASSERT_GT(coordinator_port, 0) << cluster.Logs();
  ASSERT_GT(worker_port, 0) << cluster.Logs();
  // The port is in the structured log too, for whoever has no port file.
  EXPECT_NE(cluster.coordinator().log_text().find(absl::StrCat(
                "event=metrics_listening flag=--metrics-listen listen=127.0.0.1:0 port=",
                coordinator_port)),
            std::string::npos)
      << cluster.Logs();
  EXPECT_EQ(HttpGet(coordinator_port, "/").status, 404);

  const Samples coordinator_before = Scrape(coordinator_port, dir, "coordinator");
  const Samples worker_before = Scrape(worker_port, dir, "worker");
  EXPECT_EQ(Value(coordinator_before, "tilecast_worker_threads", "coordinator"), 2);
  EXPECT_EQ(Value(coordinator_before, "tilecast_workers{state=\"idle\"}", "coordinator"), 1);
  EXPECT_EQ(Value(worker_before, "tilecast_worker_render_threads", "worker"), 2);

  client::JobRequest request;
  request.scene = WriteTestScene(cluster.dir() / "scene");
  request.width = 64;
  request.height = 48;
  request.tile_size = 16;  // 4 x 3 = 12 tiles.
  absl::StatusOr<client::Submitted> submitted = client::Submit(Call(cluster), request);
  ASSERT_TRUE(submitted.ok()) << submitted.status();
  absl::StatusOr<v1::JobStatus> done = cluster.WaitForJob(submitted->job_id);
  ASSERT_TRUE(done.ok()) << done.status() << cluster.Logs();
  ASSERT_EQ(done->state(), v1::JOB_STATE_COMPLETED) << done->error() << cluster.Logs();
  const double tiles = double(done->tiles_total());
  ASSERT_EQ(tiles, 12);

  const Samples coordinator = Scrape(coordinator_port, dir, "coordinator");
  const auto coordinator_delta = [&](const std::string& key) {
    return Value(coordinator, key, "coordinator") - Value(coordinator_before, key, "coordinator");
  };
  EXPECT_EQ(coordinator_delta("tilecast_tiles_completed_total"), tiles);
  EXPECT_EQ(coordinator_delta("tilecast_tile_latency_seconds_count"), tiles);
  EXPECT_EQ(Value(coordinator, "tilecast_tile_latency_seconds_bucket{le=\"+Inf\"}", "coordinator"),
            Value(coordinator, "tilecast_tile_latency_seconds_count", "coordinator"));
  EXPECT_GT(coordinator_delta("tilecast_tile_latency_seconds_sum"), 0);
  EXPECT_GE(coordinator_delta("tilecast_tiles_dispatched_total"), tiles);
  EXPECT_EQ(SumOf(coordinator, "tilecast_queue_tiles"), 0);
  EXPECT_EQ(Value(coordinator, "tilecast_jobs{state=\"completed\"}", "coordinator"), 1);
  EXPECT_EQ(Value(coordinator, "tilecast_jobs{state=\"running\"}", "coordinator"), 0);
  EXPECT_EQ(Value(coordinator, "tilecast_tiles_in_flight", "coordinator"), 0);
  // The metrics are the stats ListWorkers reports, read the same way.
  const v1::CoordinatorStats stats = cluster.Stats();
  EXPECT_EQ(stats.tiles_completed(), int64_t(tiles));
  EXPECT_EQ(Value(coordinator, "tilecast_tiles_dispatched_total", "coordinator"),
            double(stats.tiles_dispatched()));
  EXPECT_EQ(Value(coordinator, "tilecast_jobs_submitted_total", "coordinator"), 1);

  // Bytes: what the coordinator served, the one worker downloaded; what the worker sent as
  // pixels, the coordinator received with the uploads. The worker counts a write once it
  // returned, so its side is polled.
  Samples worker;
  const auto worker_delta = [&](const std::string& key) {
    return Value(worker, key, "worker") - Value(worker_before, key, "worker");
  };
  const double pixel_bytes = Value(coordinator, "tilecast_bytes_received_total", "coordinator") -
                             double(stats.bytes_uploaded());
  EXPECT_GT(pixel_bytes, 0);
  EXPECT_TRUE(WaitFor(
      [&] {
        worker = ParseExposition(HttpGet(worker_port, "/metrics").body, "worker");
        return worker_delta("tilecast_worker_tiles_rendered_total") >= tiles &&
               Value(worker, "tilecast_worker_bytes_sent_total", "worker") == pixel_bytes;
      },
      absl::Seconds(10)))
      << "worker tiles_rendered +" << worker_delta("tilecast_worker_tiles_rendered_total")
      << ", bytes_sent " << Value(worker, "tilecast_worker_bytes_sent_total", "worker")
      << " (coordinator received " << pixel_bytes << " pixel bytes)";
  worker = Scrape(worker_port, dir, "worker");
  EXPECT_GE(worker_delta("tilecast_worker_tile_render_seconds_count"), tiles);
  EXPECT_EQ(Value(worker, "tilecast_worker_bytes_received_total", "worker"),
            Value(coordinator, "tilecast_bytes_sent_total", "coordinator"));
  EXPECT_GT(Value(worker, "tilecast_worker_bytes_received_total", "worker"), 0);
  EXPECT_EQ(worker_delta("tilecast_worker_scene_cache_misses_total"), 1);
  EXPECT_EQ(Value(worker, "tilecast_worker_registered", "worker"), 1);
  EXPECT_EQ(Value(worker, "tilecast_worker_render_threads_busy", "worker"), 0);
  EXPECT_EQ(Value(worker, "tilecast_worker_tiles_queued", "worker"), 0);
  EXPECT_GT(Value(worker, "tilecast_worker_disk_cache_bytes", "worker"), 0);

  // Stopped cleanly with their endpoints up, both exit 0 (in the sanitizer tiers: the endpoint's
  // shutdown ran without a report).
  cluster.worker(0).Signal(SIGTERM);
  EXPECT_EQ(cluster.worker(0).Wait(ScaledTimeout(absl::Seconds(30))), 0) << cluster.Logs();
  cluster.coordinator().Signal(SIGTERM);
  EXPECT_EQ(cluster.coordinator().Wait(ScaledTimeout(absl::Seconds(30))), 0) << cluster.Logs();

  std::error_code ec;
  if (!::testing::Test::HasFailure()) fs::remove_all(dir, ec);
}

// A listening socket of the test's own, on 127.0.0.1: its port is taken while it lives.
class TakenPort {
 public:
  TakenPort() {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t size = sizeof address;
    if (fd_ < 0 || bind(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0 ||
        listen(fd_, 1) != 0 ||
        getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &size) != 0) {
      ADD_FAILURE() << "taking a port: " << std::strerror(errno);
      return;
    }
    port_ = ntohs(address.sin_port);
  }
  ~TakenPort() {
    if (fd_ >= 0) close(fd_);
  }
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

TEST(Metrics, ListenOnATakenPortIsAStartupErrorNamingTheFlag) {
  const fs::path dir = MakeTempDir("metrics-taken");
  const TakenPort taken;
  ASSERT_GT(taken.port(), 0);
  const std::string address = absl::StrCat("127.0.0.1:", taken.port());
  const std::string expected =
      absl::StrCat("--metrics-listen ", address, ": cannot bind (Address already in use)");

  Process coordinator(TILECAST_COORDINATOR_BIN,
                      {"--listen", "127.0.0.1:0", "--insecure-plaintext", "--no-auth", "--data-dir",
                       (dir / "data").string(), "--metrics-listen", address},
                      dir / "coordinator.log");
  EXPECT_EQ(coordinator.Wait(ScaledTimeout(absl::Seconds(20))), 1) << coordinator.log_text();
  EXPECT_NE(coordinator.log_text().find(absl::StrCat("tilecast-coordinator: ", expected)),
            std::string::npos)
      << coordinator.log_text();

  // The worker fails before it dials: no coordinator is needed.
  Process worker(TILECAST_WORKER_BIN,
                 {"--coordinator", "127.0.0.1:1", "--insecure-plaintext", "--cache-dir",
                  (dir / "cache").string(), "--metrics-listen", address},
                 dir / "worker.log");
  EXPECT_EQ(worker.Wait(ScaledTimeout(absl::Seconds(20))), 1) << worker.log_text();
  EXPECT_NE(worker.log_text().find(absl::StrCat("tilecast-worker: ", expected)), std::string::npos)
      << worker.log_text();

  // Not an address at all: refused before binding, also naming the flag.
  Process malformed(TILECAST_WORKER_BIN,
                    {"--coordinator", "127.0.0.1:1", "--insecure-plaintext", "--cache-dir",
                     (dir / "cache").string(), "--metrics-listen", "9100"},
                    dir / "malformed.log");
  EXPECT_EQ(malformed.Wait(ScaledTimeout(absl::Seconds(20))), 1) << malformed.log_text();
  EXPECT_NE(malformed.log_text().find("tilecast-worker: --metrics-listen \"9100\": expected "
                                      "HOST:PORT"),
            std::string::npos)
      << malformed.log_text();

  std::error_code ec;
  if (!::testing::Test::HasFailure()) fs::remove_all(dir, ec);
}

}  // namespace
}  // namespace tilecast::testing
