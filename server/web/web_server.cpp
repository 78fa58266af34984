#include "server/web/web_server.h"

#include <httplib.h>

#include <atomic>
#include <map>
#include <thread>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/sync/sync.h"
#include "common/types/image_format.h"
#include "common/wire/wire.h"
#include "nlohmann/json.hpp"
#include "server/web/assets.h"
#include "server/web/job_hub.h"
#include "server/web/session_cookie.h"
#include "spdlog/spdlog.h"
#include "tilecast/v1/render_service.grpc.pb.h"

namespace tilecast::server::web {
namespace {

constexpr char kCookieName[] = "tilecast_session";
constexpr size_t kMaxBodyBytes = 64 << 10;

int HttpStatusFor(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kOk:
      return 200;
    case absl::StatusCode::kInvalidArgument:
    case absl::StatusCode::kOutOfRange:
      return 400;
    case absl::StatusCode::kUnauthenticated:
      return 401;
    case absl::StatusCode::kPermissionDenied:
      return 403;
    case absl::StatusCode::kNotFound:
      return 404;
    case absl::StatusCode::kAlreadyExists:
    case absl::StatusCode::kFailedPrecondition:
    case absl::StatusCode::kAborted:
      return 409;
    case absl::StatusCode::kResourceExhausted:
      return 429;
    case absl::StatusCode::kUnavailable:
      return 503;
    case absl::StatusCode::kDeadlineExceeded:
      return 504;
    default:
      return 500;
  }
}

absl::Status FromGrpc(const grpc::Status& s) {
  return absl::Status(absl::StatusCode(int(s.error_code())), s.error_message());
}

void ReplyJson(httplib::Response& res, int status, const std::string& body) {
  res.status = status;
  res.set_header("Cache-Control", "no-store");
  res.set_content(body, "application/json");
}

void ReplyError(httplib::Response& res, const absl::Status& status) {
  ReplyJson(res, HttpStatusFor(status.code()),
            nlohmann::json{{"error", std::string(status.message())},
                           {"code", absl::StatusCodeToString(status.code())}}
                .dump());
}

std::string CookieValue(const httplib::Request& req, std::string_view name) {
  const std::string header = req.get_header_value("Cookie");
  for (absl::string_view part : absl::StrSplit(header, ';')) {
    part = absl::StripAsciiWhitespace(part);
    if (absl::ConsumePrefix(&part, absl::string_view(name.data(), name.size())) &&
        absl::ConsumePrefix(&part, "=")) {
      return std::string(part);
    }
  }
  return "";
}

}  // namespace

class WebServer::Impl {
 public:
  explicit Impl(WebOptions options, std::unique_ptr<SessionSealer> sealer)
      : options_(std::move(options)),
        sealer_(std::move(sealer)),
        stub_(v1::RenderService::NewStub(options_.channel)),
        secure_(!options_.tls_cert_file.empty()) {
    if (secure_) {
      server_ = std::make_unique<httplib::SSLServer>(options_.tls_cert_file.c_str(),
                                                     options_.tls_key_file.c_str());
    } else {
      server_ = std::make_unique<httplib::Server>();
    }
  }

  absl::Status Listen();
  void Stop();
  int port() const { return port_; }

 private:
  // The caller of one request: its token (empty with --no-auth) and who it is.
  struct Caller {
    std::string cookie;
    std::string token;
    WebUser user;
  };
  absl::StatusOr<Caller> Authenticate(const httplib::Request& req) const;
  // Cross-site request forgery: a POST must come from this page (Origin), be JSON (a plain form
  // cannot send it), and carry the session's CSRF token.
  absl::Status CheckPost(const httplib::Request& req, const Caller* caller) const;
  std::unique_ptr<grpc::ClientContext> Context(const Caller& caller) const;
  std::string SessionCookie(const std::string& value, absl::Duration max_age) const;
  std::string SessionJson(const Caller& caller) const;

  void Routes();
  void Login(const httplib::Request& req, httplib::Response& res);
  void Session(const httplib::Request& req, httplib::Response& res);
  void ListJobs(const Caller& caller, const httplib::Request& req, httplib::Response& res);
  void GetJob(const Caller& caller, const std::string& job, httplib::Response& res);
  void Events(const Caller& caller, const std::string& job, httplib::Response& res);
  void Image(const Caller& caller, const std::string& job, httplib::Response& res);
  void Cancel(const Caller& caller, const std::string& job, httplib::Response& res);
  void Priority(const Caller& caller, const httplib::Request& req, const std::string& job,
                httplib::Response& res);
  void Workers(const Caller& caller, httplib::Response& res);
  std::shared_ptr<JobHub> HubFor(const std::string& job, const std::string& token);
  void ReleaseHub(const std::string& job, const std::shared_ptr<JobHub>& hub);

  // Wraps a handler that needs a logged-in caller (and, for POST, CheckPost).
  httplib::Server::Handler Authed(
      bool post, std::function<void(const Caller&, const httplib::Request&, httplib::Response&)> f);

  const WebOptions options_;
  const std::unique_ptr<SessionSealer> sealer_;
  const std::unique_ptr<v1::RenderService::Stub> stub_;
  const bool secure_;
  std::unique_ptr<httplib::Server> server_;
  std::thread thread_;
  int port_ = 0;
  std::atomic<bool> stopping_{false};
  std::atomic<int> event_streams_{0};
  Mutex mu_;
  std::map<std::string, std::shared_ptr<JobHub>> hubs_ ABSL_GUARDED_BY(mu_);
};

absl::StatusOr<WebServer::Impl::Caller> WebServer::Impl::Authenticate(
    const httplib::Request& req) const {
  Caller caller;
  caller.cookie = CookieValue(req, kCookieName);
  std::optional<web::Session> session =
      caller.cookie.empty() ? std::nullopt
                            : sealer_->Unseal(caller.cookie, absl::Now(), options_.session_max_age);
  if (!options_.auth_enabled) {
    caller.user = {"", "admin", false};
    if (!session) caller.cookie.clear();  // Only a cookie sealed here carries a CSRF token.
    return caller;
  }
  if (!session) {
    return absl::UnauthenticatedError(
        "session: not logged in, or the session expired; log in with your token");
  }
  absl::StatusOr<WebUser> user = options_.authenticate(session->token);
  if (!user.ok()) {
    return absl::UnauthenticatedError(
        "session: its token is no longer accepted by the coordinator; log in again");
  }
  caller.token = std::move(session->token);
  caller.user = *std::move(user);
  return caller;
}

absl::Status WebServer::Impl::CheckPost(const httplib::Request& req, const Caller* caller) const {
  const std::string origin = req.get_header_value("Origin");
  const std::string own =
      absl::StrCat(secure_ ? "https://" : "http://", req.get_header_value("Host"));
  if (!origin.empty() && origin != own) {
    return absl::PermissionDeniedError(
        absl::StrCat("Origin: ", origin, " is not this dashboard (", own, ")"));
  }
  const std::string type = req.get_header_value("Content-Type");
  if (!absl::StartsWith(type, "application/json")) {
    return absl::InvalidArgumentError("Content-Type: must be application/json");
  }
  if (caller == nullptr) return absl::OkStatus();
  const std::string token = req.get_header_value("X-CSRF-Token");
  if (caller->cookie.empty() || token.empty() || !sealer_->CsrfMatches(caller->cookie, token)) {
    return absl::PermissionDeniedError(
        "X-CSRF-Token: missing or not this session's; the page reads it from GET /api/session");
  }
  return absl::OkStatus();
}

std::unique_ptr<grpc::ClientContext> WebServer::Impl::Context(const Caller& caller) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (!caller.token.empty()) context->AddMetadata("authorization", "Bearer " + caller.token);
  context->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  return context;
}

std::string WebServer::Impl::SessionCookie(const std::string& value, absl::Duration max_age) const {
  // Strict: no other site's page can make the browser send it, even by a top-level link.
  return absl::StrCat(kCookieName, "=", value, "; Path=/; HttpOnly; SameSite=Strict; Max-Age=",
                      absl::ToInt64Seconds(max_age), secure_ ? "; Secure" : "");
}

std::string WebServer::Impl::SessionJson(const Caller& caller) const {
  return nlohmann::json{{"user", caller.user.name},
                        {"role", caller.user.role},
                        {"csrf", sealer_->CsrfToken(caller.cookie)},
                        {"auth", options_.auth_enabled}}
      .dump();
}

httplib::Server::Handler WebServer::Impl::Authed(
    bool post, std::function<void(const Caller&, const httplib::Request&, httplib::Response&)> f) {
  return [this, post, f = std::move(f)](const httplib::Request& req, httplib::Response& res) {
    absl::StatusOr<Caller> caller = Authenticate(req);
    if (!caller.ok()) return ReplyError(res, caller.status());
    if (post) {
      if (absl::Status s = CheckPost(req, &*caller); !s.ok()) return ReplyError(res, s);
    }
    f(*caller, req, res);
  };
}

void WebServer::Impl::Login(const httplib::Request& req, httplib::Response& res) {
  if (absl::Status s = CheckPost(req, nullptr); !s.ok()) return ReplyError(res, s);
  const nlohmann::json body = nlohmann::json::parse(req.body, nullptr, false);
  if (!body.is_object() || !body.contains("token") || !body["token"].is_string() ||
      body["token"].get<std::string>().empty()) {
    return ReplyError(res, absl::InvalidArgumentError("token: required, a non-empty string"));
  }
  Caller caller;
  caller.token = body["token"].get<std::string>();
  if (options_.auth_enabled) {
    absl::StatusOr<WebUser> user = options_.authenticate(caller.token);
    if (!user.ok()) {
      spdlog::info("event=dashboard_login_refused peer={}", req.remote_addr);
      return ReplyError(res, absl::UnauthenticatedError("token: not a user token of this "
                                                        "coordinator"));
    }
    caller.user = *std::move(user);
  } else {
    caller.token.clear();
    caller.user = {"", "admin", false};
  }
  caller.cookie = sealer_->Seal({caller.token, absl::Now()});
  res.set_header("Set-Cookie", SessionCookie(caller.cookie, options_.session_max_age));
  spdlog::info("event=dashboard_login user={} role={}", caller.user.name, caller.user.role);
  ReplyJson(res, 200, SessionJson(caller));
}

void WebServer::Impl::Session(const httplib::Request& req, httplib::Response& res) {
  absl::StatusOr<Caller> caller = Authenticate(req);
  if (!caller.ok()) return ReplyError(res, caller.status());
  if (caller->cookie.empty()) {  // --no-auth: a session only to carry the CSRF token.
    caller->cookie = sealer_->Seal({"", absl::Now()});
    res.set_header("Set-Cookie", SessionCookie(caller->cookie, options_.session_max_age));
  }
  ReplyJson(res, 200, SessionJson(*caller));
}

void WebServer::Impl::ListJobs(const Caller& caller, const httplib::Request& req,
                               httplib::Response& res) {
  v1::ListJobsRequest request;
  if (req.has_param("state") && !req.get_param_value("state").empty()) {
    v1::JobState state;
    const std::string name = req.get_param_value("state");
    if (!v1::JobState_Parse(name, &state) || state == v1::JOB_STATE_UNSPECIFIED) {
      return ReplyError(res, absl::InvalidArgumentError(absl::StrCat(
                                 "state: \"", name, "\" is not a job state (JOB_STATE_QUEUED, ",
                                 "JOB_STATE_RUNNING, JOB_STATE_COMPLETED, JOB_STATE_FAILED, ",
                                 "JOB_STATE_CANCELLED)")));
    }
    request.add_states(state);
  }
  if (req.has_param("page_size")) {
    int size = 0;
    if (!absl::SimpleAtoi(req.get_param_value("page_size"), &size)) {
      return ReplyError(res, absl::InvalidArgumentError("page_size: not an integer"));
    }
    request.set_page_size(size);
  }
  request.set_page_token(req.get_param_value("page_token"));
  v1::ListJobsResponse response;
  const grpc::Status s = stub_->ListJobs(Context(caller).get(), request, &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  std::string body = "{\"jobs\":[";
  for (int i = 0; i < response.jobs_size(); ++i) {
    absl::StrAppend(&body, i ? "," : "", JobJson(response.jobs(i), !caller.user.read_only));
  }
  absl::StrAppend(&body,
                  "],\"next_page_token\":", nlohmann::json(response.next_page_token()).dump(), "}");
  ReplyJson(res, 200, body);
}

void WebServer::Impl::GetJob(const Caller& caller, const std::string& job, httplib::Response& res) {
  v1::GetJobRequest request;
  request.set_job_id(job);
  v1::GetJobResponse response;
  const grpc::Status s = stub_->GetJob(Context(caller).get(), request, &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  ReplyJson(res, 200, JobJson(response.status(), !caller.user.read_only));
}

void WebServer::Impl::Cancel(const Caller& caller, const std::string& job, httplib::Response& res) {
  v1::CancelJobRequest request;
  request.set_job_id(job);
  v1::CancelJobResponse response;
  const grpc::Status s = stub_->CancelJob(Context(caller).get(), request, &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  spdlog::info("event=dashboard_cancel job={} user={}", job, caller.user.name);
  ReplyJson(res, 200, JobJson(response.status(), !caller.user.read_only));
}

void WebServer::Impl::Priority(const Caller& caller, const httplib::Request& req,
                               const std::string& job, httplib::Response& res) {
  const nlohmann::json body = nlohmann::json::parse(req.body, nullptr, false);
  if (!body.is_object() || !body.contains("priority") || !body["priority"].is_number_integer()) {
    return ReplyError(res, absl::InvalidArgumentError("priority: required, an integer"));
  }
  const int64_t priority = body["priority"].get<int64_t>();
  v1::SetJobPriorityRequest request;
  request.set_job_id(job);
  request.set_priority(int32_t(std::clamp<int64_t>(priority, INT32_MIN, INT32_MAX)));
  v1::SetJobPriorityResponse response;
  const grpc::Status s = stub_->SetJobPriority(Context(caller).get(), request, &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  ReplyJson(res, 200, JobJson(response.status(), !caller.user.read_only));
}

void WebServer::Impl::Workers(const Caller& caller, httplib::Response& res) {
  v1::ListWorkersResponse response;
  const grpc::Status s =
      stub_->ListWorkers(Context(caller).get(), v1::ListWorkersRequest(), &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  google::protobuf::util::JsonPrintOptions print;
  print.preserve_proto_field_names = true;
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(response, &json, print);
  ReplyJson(res, 200, json);
}

void WebServer::Impl::Image(const Caller& caller, const std::string& job, httplib::Response& res) {
  // The first chunk before any header, so a refusal is a proper HTTP error; the rest streams.
  struct Fetch {
    std::unique_ptr<grpc::ClientContext> context;
    std::unique_ptr<grpc::ClientReader<v1::FetchImageResponse>> reader;
    v1::FetchImageResponse chunk;
    bool first = true;
  };
  auto fetch = std::make_shared<Fetch>();
  fetch->context = Context(caller);
  fetch->context->set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(30));
  v1::FetchImageRequest request;
  request.set_job_id(job);
  fetch->reader = stub_->FetchImage(fetch->context.get(), request);
  if (!fetch->reader->Read(&fetch->chunk)) {
    const grpc::Status s = fetch->reader->Finish();
    return ReplyError(res, s.ok() ? absl::InternalError("image: empty") : FromGrpc(s));
  }
  // The file name's extension is the one the coordinator wrote the image with.
  absl::StatusOr<ImageFormat> format = wire::FromProto(fetch->chunk.format());
  const char* mime = "application/octet-stream";
  std::string extension;
  if (format.ok()) {
    extension = ImageFormatExtension(*format);
    mime = *format == ImageFormat::kExr    ? "image/x-exr"
           : *format == ImageFormat::kPng  ? "image/png"
           : *format == ImageFormat::kTiff ? "image/tiff"
                                           : "image/jpeg";
  }
  res.set_header("Content-Disposition",
                 absl::StrCat("attachment; filename=\"", job, extension, "\""));
  res.set_header("Cache-Control", "no-store");
  res.set_chunked_content_provider(mime, [fetch](size_t, httplib::DataSink& sink) {
    if (!fetch->first && !fetch->reader->Read(&fetch->chunk)) {
      if (!fetch->reader->Finish().ok()) return false;  // Cut short: the browser sees an error.
      sink.done();
      return true;
    }
    fetch->first = false;
    return sink.write(fetch->chunk.data().data(), fetch->chunk.data().size());
  });
}

std::shared_ptr<JobHub> WebServer::Impl::HubFor(const std::string& job, const std::string& token) {
  MutexLock lock(&mu_);
  std::shared_ptr<JobHub>& hub = hubs_[job];
  if (hub == nullptr) {
    hub = std::make_shared<JobHub>(JobHub::Options{.channel = options_.channel,
                                                   .job_id = job,
                                                   .token = token,
                                                   .max_display_side = options_.max_display_side,
                                                   .scratch_dir = options_.scratch_dir});
  }
  return hub;
}

void WebServer::Impl::ReleaseHub(const std::string& job, const std::shared_ptr<JobHub>& hub) {
  std::shared_ptr<JobHub> last;  // Destroyed (its thread joined) after mu_.
  {
    MutexLock lock(&mu_);
    auto it = hubs_.find(job);
    if (hub->subscribers() == 0 && it != hubs_.end() && it->second == hub) {
      last = std::move(it->second);
      hubs_.erase(it);
    }
  }
}

void WebServer::Impl::Events(const Caller& caller, const std::string& job, httplib::Response& res) {
  if (stopping_)
    return ReplyError(res, absl::UnavailableError("events: the dashboard is stopping"));
  // Each watcher's own right to see the job; the shared stream runs on the first one's token.
  v1::GetJobRequest request;
  request.set_job_id(job);
  v1::GetJobResponse response;
  const grpc::Status s = stub_->GetJob(Context(caller).get(), request, &response);
  if (!s.ok()) return ReplyError(res, FromGrpc(s));
  if (event_streams_.fetch_add(1) >= options_.max_event_streams) {
    event_streams_.fetch_sub(1);
    return ReplyError(res, absl::UnavailableError(absl::StrCat(
                               "events: ", options_.max_event_streams,
                               " dashboard pages are watching jobs already; close some")));
  }
  std::shared_ptr<JobHub> hub = HubFor(job, caller.token);
  std::shared_ptr<JobHub::Subscriber> subscriber = hub->Subscribe(!caller.user.read_only);
  auto started = std::make_shared<bool>(false);
  res.set_header("Cache-Control", "no-store");
  res.set_header("X-Accel-Buffering", "no");
  res.set_chunked_content_provider(
      "text/event-stream",
      [hub, subscriber, started](size_t, httplib::DataSink& sink) {
        if (!*started) {
          *started = true;
          static constexpr char kRetry[] = "retry: 2000\n\n";  // EventSource's reconnect delay.
          return sink.write(kRetry, sizeof(kRetry) - 1);
        }
        bool end = false;
        std::string text = hub->Next(*subscriber, absl::Seconds(15), &end);
        if (text.empty() && !end) text = ": keep-alive\n\n";
        if (!text.empty() && !sink.write(text.data(), text.size())) return false;
        if (end) sink.done();
        return true;
      },
      [this, job, hub, subscriber](bool) {
        hub->Unsubscribe(subscriber);
        ReleaseHub(job, hub);
        event_streams_.fetch_sub(1);
      });
}

void WebServer::Impl::Routes() {
  httplib::Server& s = *server_;
  s.set_default_headers({{"X-Content-Type-Options", "nosniff"},
                         {"X-Frame-Options", "DENY"},
                         {"Referrer-Policy", "no-referrer"},
                         {"Content-Security-Policy",
                          "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'"}});
  for (const Asset& asset : Assets()) {
    auto serve = [&asset](const httplib::Request&, httplib::Response& res) {
      res.set_content(std::string(asset.bytes), asset.content_type);
    };
    s.Get(asset.path, serve);
    if (asset.path == std::string_view("/index.html")) s.Get("/", serve);
  }
  s.Get("/api/session", [this](const auto& req, auto& res) { Session(req, res); });
  s.Post("/api/login", [this](const auto& req, auto& res) { Login(req, res); });
  s.Post("/api/logout", Authed(true, [this](const Caller&, const auto&, auto& res) {
           res.set_header("Set-Cookie", SessionCookie("", absl::ZeroDuration()));
           res.status = 204;
         }));
  s.Get("/api/jobs", Authed(false, [this](const Caller& c, const auto& req, auto& res) {
          ListJobs(c, req, res);
        }));
  s.Get(R"(/api/jobs/([^/]+))", Authed(false, [this](const Caller& c, const auto& req, auto& res) {
          GetJob(c, req.matches[1], res);
        }));
  s.Get(R"(/api/jobs/([^/]+)/events)",
        Authed(false, [this](const Caller& c, const auto& req, auto& res) {
          Events(c, req.matches[1], res);
        }));
  s.Get(R"(/api/jobs/([^/]+)/image)",
        Authed(false, [this](const Caller& c, const auto& req, auto& res) {
          Image(c, req.matches[1], res);
        }));
  s.Post(R"(/api/jobs/([^/]+)/cancel)",
         Authed(true, [this](const Caller& c, const auto& req, auto& res) {
           Cancel(c, req.matches[1], res);
         }));
  s.Post(R"(/api/jobs/([^/]+)/priority)",
         Authed(true, [this](const Caller& c, const auto& req, auto& res) {
           Priority(c, req, req.matches[1], res);
         }));
  s.Get("/api/workers",
        Authed(false, [this](const Caller& c, const auto&, auto& res) { Workers(c, res); }));
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;  // A handler's own error reply.
    // httplib's own refusals (no route, a body over the limit, ...) keep their HTTP status.
    const int status = res.status;
    ReplyError(res,
               absl::Status(
                   status == 404 ? absl::StatusCode::kNotFound : absl::StatusCode::kInvalidArgument,
                   absl::StrCat("path: ", req.method, " ", req.path, " (HTTP ", status, ")")));
    res.status = status;
  });
  s.set_exception_handler([](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
    ReplyError(res, absl::InternalError("the dashboard failed to answer this request"));
  });
}

absl::Status WebServer::Impl::Listen() {
  const std::string& listen = options_.listen;
  const size_t colon = listen.rfind(':');
  int port = -1;
  if (colon == std::string::npos || !absl::SimpleAtoi(listen.substr(colon + 1), &port) ||
      port < 0 || port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("--web-listen: \"", listen, "\" is not HOST:PORT"));
  }
  std::string host = listen.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  if (!server_->is_valid()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--web-listen: cannot serve HTTPS with --tls-cert ", options_.tls_cert_file.string(),
        " and --tls-key ", options_.tls_key_file.string()));
  }
  // Event streams hold a thread each for as long as a page watches, besides the page loads.
  const size_t threads = size_t(options_.max_event_streams) + 16;
  server_->new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  server_->set_payload_max_length(kMaxBodyBytes);
  server_->set_read_timeout(10, 0);
  server_->set_write_timeout(10, 0);  // A browser that stops reading loses its stream.
  server_->set_keep_alive_timeout(5);
  Routes();
  port_ =
      port == 0 ? server_->bind_to_any_port(host) : (server_->bind_to_port(host, port) ? port : -1);
  if (port_ <= 0) {
    return absl::UnavailableError(
        absl::StrCat("--web-listen: cannot listen on ", listen, ": ", std::strerror(errno)));
  }
  thread_ = std::thread([this] { server_->listen_after_bind(); });
  return absl::OkStatus();
}

void WebServer::Impl::Stop() {
  if (stopping_.exchange(true)) return;
  {
    MutexLock lock(&mu_);
    for (auto& [job, hub] : hubs_) hub->Stop();  // Every event stream ends now.
  }
  server_->stop();
  if (thread_.joinable()) thread_.join();
  MutexLock lock(&mu_);
  hubs_.clear();
}

absl::StatusOr<std::unique_ptr<WebServer>> WebServer::Start(WebOptions options) {
  absl::StatusOr<std::unique_ptr<SessionSealer>> sealer =
      SessionSealer::FromKeyFile(options.session_key_file);
  if (!sealer.ok()) return sealer.status();
  auto impl = std::make_unique<Impl>(std::move(options), *std::move(sealer));
  if (absl::Status s = impl->Listen(); !s.ok()) return s;
  return std::unique_ptr<WebServer>(new WebServer(std::move(impl)));
}

WebServer::WebServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
WebServer::~WebServer() { Stop(); }
int WebServer::port() const { return impl_->port(); }
void WebServer::Stop() { impl_->Stop(); }

}  // namespace tilecast::server::web
