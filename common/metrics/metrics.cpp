#include "common/metrics/metrics.h"

#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <prometheus/text_serializer.h>
#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace tilecast::metrics {
namespace {

constexpr std::array<double, 15> kLatencyBucketsSeconds = {
    0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60};

// One connection may take this long, request to last byte: a client that stalls cannot keep the
// endpoint (it answers one at a time) from the next scrape for longer.
constexpr absl::Duration kConnectionDeadline = absl::Seconds(5);
// A scrape's request is a line and a few headers; more is not a scraper.
constexpr size_t kMaxRequestBytes = 8192;
// What Prometheus expects of the text exposition format.
constexpr char kTextFormat[] = "text/plain; version=0.0.4; charset=utf-8";

// HOST:PORT with a non-empty host (IPv6 in brackets) and a decimal port in [0, 65535].
bool IsHostPort(const std::string& listen) {
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0) return false;
  const std::string_view host(listen.data(), colon);
  const std::string_view port(listen.data() + colon + 1, listen.size() - colon - 1);
  if (port.empty() || port.size() > 5 ||
      !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }) ||
      std::stoi(std::string(port)) > 65535) {
    return false;
  }
  if (std::any_of(host.begin(), host.end(),
                  [](char c) { return std::isspace(static_cast<unsigned char>(c)); })) {
    return false;
  }
  const bool bracketed = host.front() == '[';
  if (bracketed != (host.back() == ']')) return false;
  return bracketed ? host.size() > 2 : host.find(':') == std::string_view::npos;
}

// Waits until `fd` is ready for `events`; false at the deadline or on an error.
bool WaitReady(int fd, short events, absl::Time deadline) {
  while (true) {
    const absl::Duration left = deadline - absl::Now();
    if (left <= absl::ZeroDuration()) return false;
    pollfd p{fd, events, 0};
    const int ready = poll(&p, 1, int(absl::ToInt64Milliseconds(left)) + 1);
    if (ready > 0) return (p.revents & (events | POLLHUP)) != 0 && (p.revents & POLLERR) == 0;
    if (ready < 0 && errno != EINTR) return false;
  }
}

// Writes all of `data` before the deadline; false if the client went away or stalled.
bool Send(int connection, const std::string& data, absl::Time deadline) {
  size_t sent = 0;
  while (sent < data.size()) {
    if (!WaitReady(connection, POLLOUT, deadline)) return false;
    // MSG_NOSIGNAL: a client that closed early must not raise SIGPIPE in the service.
    const ssize_t n = send(connection, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno != EINTR && errno != EAGAIN) return false;
    if (n > 0) sent += size_t(n);
  }
  return true;
}

std::string Response(int code, const char* reason, const std::string& body,
                     const std::string& extra_headers = "",
                     const char* content_type = "text/plain; charset=utf-8") {
  // One response per connection: no keep-alive bookkeeping, and Prometheus reconnects anyway.
  return absl::StrCat("HTTP/1.1 ", code, " ", reason, "\r\nContent-Type: ", content_type,
                      "\r\nContent-Length: ", body.size(), "\r\n", extra_headers,
                      "Connection: close\r\n\r\n", body);
}

// Ends the response, then reads what the client may still send until it closes (bounded): a
// close with unread bytes would reset the connection, and the client could lose the response.
void Finish(int connection) {
  shutdown(connection, SHUT_WR);
  const absl::Time deadline = absl::Now() + absl::Seconds(1);
  char buffer[1024];
  while (WaitReady(connection, POLLIN, deadline) &&
         recv(connection, buffer, sizeof buffer, 0) > 0) {
  }
  close(connection);
}

}  // namespace

std::span<const double> LatencyBucketsSeconds() { return kLatencyBucketsSeconds; }

HistogramCounts::HistogramCounts(std::span<const double> upper_bounds)
    : upper_bounds_(upper_bounds.begin(), upper_bounds.end()),
      bucket_counts_(upper_bounds.size() + 1, 0) {}

void HistogramCounts::Observe(double value) {
  // The first bound at or above the value: Prometheus buckets are `le` (less or equal).
  const size_t bucket = size_t(std::lower_bound(upper_bounds_.begin(), upper_bounds_.end(), value) -
                               upper_bounds_.begin());
  ++bucket_counts_[bucket];
  ++count_;
  sum_ += value;
}

std::vector<uint64_t> HistogramCounts::CumulativeCounts() const {
  std::vector<uint64_t> cumulative(upper_bounds_.size());
  uint64_t running = 0;
  for (size_t i = 0; i < upper_bounds_.size(); ++i) {
    running += bucket_counts_[i];
    cumulative[i] = running;
  }
  return cumulative;
}

void MetricFamilies::Counter(std::string name, std::string help, double value) {
  prometheus::MetricFamily& family = families_.emplace_back();
  family.name = std::move(name);
  family.help = std::move(help);
  family.type = prometheus::MetricType::Counter;
  family.metric.emplace_back().counter.value = value;
}

void MetricFamilies::Gauge(std::string name, std::string help, double value) {
  prometheus::MetricFamily& family = families_.emplace_back();
  family.name = std::move(name);
  family.help = std::move(help);
  family.type = prometheus::MetricType::Gauge;
  family.metric.emplace_back().gauge.value = value;
}

void MetricFamilies::LabelledGauge(std::string name, std::string help, const std::string& label,
                                   const std::vector<std::pair<std::string, double>>& values) {
  prometheus::MetricFamily& family = families_.emplace_back();
  family.name = std::move(name);
  family.help = std::move(help);
  family.type = prometheus::MetricType::Gauge;
  for (const auto& [label_value, value] : values) {
    prometheus::ClientMetric& metric = family.metric.emplace_back();
    metric.label.push_back({label, label_value});
    metric.gauge.value = value;
  }
}

void MetricFamilies::Histogram(std::string name, std::string help, const HistogramCounts& counts) {
  prometheus::MetricFamily& family = families_.emplace_back();
  family.name = std::move(name);
  family.help = std::move(help);
  family.type = prometheus::MetricType::Histogram;
  prometheus::ClientMetric::Histogram& histogram = family.metric.emplace_back().histogram;
  histogram.sample_count = counts.count();
  histogram.sample_sum = counts.sum();
  const std::vector<uint64_t> cumulative = counts.CumulativeCounts();
  for (size_t i = 0; i < cumulative.size(); ++i) {
    // The text serializer adds the +Inf bucket (sample_count) after the last finite one.
    histogram.bucket.push_back({cumulative[i], counts.upper_bounds()[i]});
  }
}

absl::StatusOr<std::unique_ptr<MetricsEndpoint>> MetricsEndpoint::Start(const std::string& listen,
                                                                        const std::string& flag,
                                                                        Collect collect) {
  if (!IsHostPort(listen)) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " \"", listen,
                     "\": expected HOST:PORT (0.0.0.0:PORT for every interface, [::]:PORT for "
                     "IPv6; port 0 picks a free one)"));
  }
  const size_t colon = listen.rfind(':');
  std::string host = listen.substr(0, colon);
  if (host.front() == '[') host = host.substr(1, host.size() - 2);
  const std::string port = listen.substr(colon + 1);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* addresses = nullptr;
  if (const int error = getaddrinfo(host.c_str(), port.c_str(), &hints, &addresses); error != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(flag, " ", listen, ": cannot resolve \"", host, "\": ", gai_strerror(error)));
  }
  std::unique_ptr<MetricsEndpoint> endpoint(new MetricsEndpoint(std::move(collect)));
  // The first address that binds (a name may resolve to IPv6 and IPv4); the last error if none.
  std::string bind_error = "no address";
  for (const addrinfo* a = addresses; a != nullptr && endpoint->listen_fd_ < 0; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      bind_error = std::strerror(errno);
      continue;
    }
    // A restarted process rebinds at once despite connections of the last one in TIME_WAIT; a
    // socket still listening on the port keeps it refused (Linux).
    const int on = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
    if (bind(fd, a->ai_addr, a->ai_addrlen) != 0 || ::listen(fd, 16) != 0) {
      bind_error = std::strerror(errno);
      close(fd);
      continue;
    }
    endpoint->listen_fd_ = fd;
  }
  freeaddrinfo(addresses);
  if (endpoint->listen_fd_ < 0) {
    return absl::UnavailableError(
        absl::StrCat(flag, " ", listen, ": cannot bind (", bind_error, ")"));
  }
  sockaddr_storage bound{};
  socklen_t bound_size = sizeof bound;
  getsockname(endpoint->listen_fd_, reinterpret_cast<sockaddr*>(&bound), &bound_size);
  endpoint->port_ =
      ntohs(bound.ss_family == AF_INET6 ? reinterpret_cast<const sockaddr_in6*>(&bound)->sin6_port
                                        : reinterpret_cast<const sockaddr_in*>(&bound)->sin_port);
  endpoint->wake_fd_ = eventfd(0, EFD_CLOEXEC);
  if (endpoint->wake_fd_ < 0) {
    return absl::InternalError(absl::StrCat(flag, ": eventfd: ", std::strerror(errno)));
  }
  endpoint->thread_ = std::thread([e = endpoint.get()] { e->ServeLoop(); });
  spdlog::info("event=metrics_listening flag={} listen={} port={}", flag, listen, endpoint->port_);
  return endpoint;
}

MetricsEndpoint::~MetricsEndpoint() {
  if (thread_.joinable()) {
    const uint64_t one = 1;
    // The eventfd counter cannot overflow from one write: the write cannot fail.
    (void)!write(wake_fd_, &one, sizeof one);
    thread_.join();
  }
  if (wake_fd_ >= 0) close(wake_fd_);
  if (listen_fd_ >= 0) close(listen_fd_);
}

void MetricsEndpoint::ServeLoop() {
  pthread_setname_np(pthread_self(), "metrics-http");
  pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_fd_, POLLIN, 0}};
  while (true) {
    if (poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      spdlog::error("event=metrics_stopped error=\"poll: {}\"", std::strerror(errno));
      return;
    }
    if (fds[1].revents != 0) return;
    if ((fds[0].revents & POLLIN) == 0) continue;
    const int connection = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (connection < 0) {
      // Out of file descriptors: the pending connection stays and poll would report it at once
      // again; wait a little instead of spinning. Other errors concern that one connection.
      if (errno == EMFILE || errno == ENFILE) poll(nullptr, 0, 100);
      continue;
    }
    Answer(connection);
    Finish(connection);
  }
}

void MetricsEndpoint::Answer(int connection) {
  const absl::Time deadline = absl::Now() + kConnectionDeadline;
  std::string request;
  size_t header_end = std::string::npos;
  while (header_end == std::string::npos && request.size() <= kMaxRequestBytes) {
    if (!WaitReady(connection, POLLIN, deadline)) return;
    char buffer[2048];
    const ssize_t n = recv(connection, buffer, sizeof buffer, 0);
    if (n <= 0) return;
    request.append(buffer, size_t(n));
    header_end = request.find("\r\n\r\n");
  }
  if (header_end == std::string::npos) {
    Send(connection, Response(400, "Bad Request", "request header over 8 KiB\n"), deadline);
    return;
  }
  // "GET /metrics HTTP/1.1": a query string is allowed (and ignored), nothing else is served.
  const std::string line = request.substr(0, request.find("\r\n"));
  const size_t method_end = line.find(' ');
  const size_t target_end =
      method_end == std::string::npos ? std::string::npos : line.find(' ', method_end + 1);
  if (target_end == std::string::npos || line.compare(target_end + 1, 5, "HTTP/") != 0) {
    Send(connection, Response(400, "Bad Request", "expected GET /metrics HTTP/1.1\n"), deadline);
    return;
  }
  const std::string method = line.substr(0, method_end);
  std::string target = line.substr(method_end + 1, target_end - method_end - 1);
  target = target.substr(0, target.find('?'));
  if (method != "GET" && method != "HEAD") {
    Send(connection,
         Response(405, "Method Not Allowed", "only GET /metrics\n", "Allow: GET, HEAD\r\n"),
         deadline);
    return;
  }
  if (target != "/metrics") {
    Send(connection, Response(404, "Not Found", "metrics are at /metrics\n"), deadline);
    return;
  }
  const std::string body = prometheus::TextSerializer().Serialize(collect_());
  std::string response = Response(200, "OK", body, "", kTextFormat);
  if (method == "HEAD") response.resize(response.size() - body.size());
  Send(connection, response, deadline);
}

}  // namespace tilecast::metrics
