// The web dashboard's HTTP API (server/web) against a real coordinator on its in-process channel
// with fake workers: what a browser gets back, status codes and messages included. The browser
// itself is tests/web (ctest label `web`); this runs in the service label, under TSAN too.
#include <httplib.h>

#include <set>
#include <thread>

#include "absl/strings/escaping.h"
#include "absl/strings/str_split.h"
#include "nlohmann/json.hpp"
#include "server/web/display_image.h"
#include "tests/service/coordinator_fixture.h"

namespace tilecast::server {
namespace {

struct Reply {
  int status = 0;
  nlohmann::json body;
  std::string set_cookie;
};

// One server-sent event.
struct Event {
  std::string name;
  nlohmann::json data;
};

std::vector<Event> ParseEvents(const std::string& stream) {
  std::vector<Event> events;
  for (absl::string_view block : absl::StrSplit(stream, "\n\n", absl::SkipEmpty())) {
    Event e;
    for (absl::string_view line : absl::StrSplit(block, '\n')) {
      if (absl::ConsumePrefix(&line, "event: ")) e.name = std::string(line);
      if (absl::ConsumePrefix(&line, "data: ")) e.data = nlohmann::json::parse(line);
    }
    if (!e.name.empty()) events.push_back(std::move(e));
  }
  return events;
}

// Whether `stream` holds the whole of an event `name`, data line and blank line included: a
// reader that stops at the event's name may have only part of its data.
bool HasWholeEvent(const std::string& stream, const std::string& name) {
  const size_t start = stream.find("event: " + name + "\n");
  return start != std::string::npos && stream.find("\n\n", start) != std::string::npos;
}

// The red channel of display pixel (u, v) of a snapshot or tile's binary16 RGBA.
float Red(const nlohmann::json& rgba_base64, int u, int v, int width) {
  std::string bytes;
  EXPECT_TRUE(absl::Base64Unescape(rgba_base64.get<std::string>(), &bytes));
  uint16_t half = 0;
  std::memcpy(&half, bytes.data() + (size_t(v) * size_t(width) + size_t(u)) * 8, 2);
  return web::HalfToFloat(half);
}

// The picture a page builds from a stream's snapshot and tile events, and the workers of its
// tiles ("" for a finished job's image standing in for its dropped tiles).
struct Picture {
  explicit Picture(const std::vector<Event>& events, int width, int height)
      : width(width), red(size_t(width) * size_t(height), -1.0f) {
    for (const Event& e : events) {
      if (e.name == "snapshot") {
        for (const auto& tile : e.data["tiles"]) Paint(tile, e.data["rgba"], true);
      } else if (e.name == "tiles") {
        for (const auto& tile : e.data["tiles"]) Paint(tile, tile["rgba"], false);
      }
    }
  }
  void Paint(const nlohmann::json& tile, const nlohmann::json& rgba, bool whole_display) {
    const auto& d = tile["display"];
    const int u0 = d[0], v0 = d[1], u1 = d[2], v1 = d[3];
    for (int v = v0; v < v1; ++v) {
      for (int u = u0; u < u1; ++u) {
        red[size_t(v) * size_t(width) + size_t(u)] =
            whole_display ? Red(rgba, u, v, width) : Red(rgba, u - u0, v - v0, u1 - u0);
      }
    }
    workers.insert(tile["worker_id"].get<std::string>());
  }
  float at(int x, int y) const { return red[size_t(y) * size_t(width) + size_t(x)]; }
  int width;
  std::vector<float> red;
  std::set<std::string> workers;
};

class WebServerTest : public CoordinatorTest {
 protected:
  void SetUp() override {
    data_dir_ = fs::temp_directory_path() /
                ("tilecast-web-test-" + std::to_string(getpid()) + "-" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(data_dir_);
  }
  void StartWithUsers() {
    const fs::path users = data_dir_.parent_path() / (data_dir_.filename().string() + ".users");
    const fs::path workers = data_dir_.parent_path() / (data_dir_.filename().string() + ".workers");
    std::ofstream(users) << R"({"users": [)"
                         << R"({"name": "alice", "role": "user", "token_sha256": ")"
                         << rpc::Sha256Hex("alice-token") << R"("},)"
                         << R"({"name": "bob", "role": "viewer", "token_sha256": ")"
                         << rpc::Sha256Hex("bob-token") << R"("}]})";
    std::ofstream(workers) << rpc::Sha256Hex("join-token") << "\n";
    extra_files_ = {users, workers};
    token_ = "alice-token";
    StartCoordinator(/*duplicates=*/false, [&](CoordinatorOptions& o) {
      o.data_dir = data_dir_;
      o.no_auth = false;
      o.users_file = users;
      o.worker_token_file = workers;
      o.web_listen = "127.0.0.1:0";
    });
    ASSERT_GT(coordinator_->web_port(), 0);
    http_ = std::make_unique<httplib::Client>("127.0.0.1", coordinator_->web_port());
    http_->set_read_timeout(20, 0);
  }
  void TearDown() override {
    http_.reset();
    render_.reset();
    channel_.reset();
    coordinator_.reset();
    fs::remove_all(data_dir_);
    for (const fs::path& f : extra_files_) fs::remove(f);
  }

  Reply Send(const std::string& method, const std::string& path, const std::string& cookie = "",
             const std::string& body = "", httplib::Headers headers = {}) {
    if (!cookie.empty()) headers.emplace("Cookie", "tilecast_session=" + cookie);
    httplib::Result r = method == "GET"
                            ? http_->Get(path, headers)
                            : http_->Post(path, headers, body,
                                          headers.count("Content-Type") ? "" : "application/json");
    Reply reply;
    if (!r) {
      ADD_FAILURE() << method << " " << path << ": " << httplib::to_string(r.error());
      return reply;
    }
    reply.status = r->status;
    reply.body = nlohmann::json::parse(r->body, nullptr, false);
    reply.set_cookie = r->get_header_value("Set-Cookie");
    return reply;
  }
  // Logs in; returns the cookie value and sets csrf_.
  std::string Login(const std::string& token) {
    const Reply r = Send("POST", "/api/login", "", nlohmann::json{{"token", token}}.dump());
    EXPECT_EQ(r.status, 200) << r.body.dump();
    csrf_ = r.body.value("csrf", "");
    const size_t start = r.set_cookie.find('=') + 1;
    return r.set_cookie.substr(start, r.set_cookie.find(';') - start);
  }
  httplib::Headers Csrf() const { return {{"X-CSRF-Token", csrf_}}; }

  fs::path data_dir_;
  std::unique_ptr<httplib::Client> http_;
  std::string csrf_;
  std::vector<fs::path> extra_files_;
};

TEST_F(WebServerTest, LoginRefusesWhatIsNotAUserTokenAndTheSessionCarriesTheRole) {
  StartWithUsers();
  Reply r = Send("GET", "/api/session");
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(r.body["code"], "UNAUTHENTICATED");
  EXPECT_EQ(r.body["error"],
            "session: not logged in, or the session expired; log in with your token");
  r = Send("POST", "/api/login", "", R"({"token": "guessed"})");
  EXPECT_EQ(r.status, 401);
  EXPECT_EQ(r.body["error"], "token: not a user token of this coordinator");
  r = Send("POST", "/api/login", "", R"({"token": "join-token"})");
  EXPECT_EQ(r.status, 401) << "a worker's join token is no user's";
  r = Send("POST", "/api/login", "", R"({"tok": 1})");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "token: required, a non-empty string");
  r = Send("POST", "/api/login", "", R"({"token": "alice-token"})",
           {{"Content-Type", "text/plain"}});
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "Content-Type: must be application/json");

  r = Send("POST", "/api/login", "", std::string(100 << 10, ' '));
  EXPECT_EQ(r.status, 413) << "a body over the 64 KiB limit keeps httplib's status";
  EXPECT_NE(r.body.value("error", "").find("POST /api/login (HTTP 413)"), std::string::npos)
      << r.body.dump();

  r = Send("POST", "/api/login", "", R"({"token": "alice-token"})");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.body["user"], "alice");
  EXPECT_EQ(r.body["role"], "user");
  EXPECT_NE(r.set_cookie.find("; HttpOnly; SameSite=Strict; Max-Age=43200"), std::string::npos)
      << r.set_cookie;
  EXPECT_EQ(r.set_cookie.find("alice-token"), std::string::npos) << "the token is sealed";
  const std::string alice = Login("alice-token");
  r = Send("GET", "/api/session", alice);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body["user"], "alice");
  EXPECT_EQ(r.body["csrf"], csrf_);
  EXPECT_EQ(Send("GET", "/api/session", alice.substr(0, alice.size() - 2) + "AA").status, 401)
      << "a tampered cookie";
  Login("bob-token");
  r = Send("GET", "/api/session", Login("bob-token"));
  EXPECT_EQ(r.body["role"], "viewer");
}

TEST_F(WebServerTest, ActionsNeedThisSessionsCsrfTokenThisOriginAndTheRight) {
  StartWithUsers();
  const std::string job = Submit(16, 16, 8);
  const std::string bob = Login("bob-token");
  const std::string bob_csrf = csrf_;
  const std::string alice = Login("alice-token");
  const std::string cancel = "/api/jobs/" + job + "/cancel";

  Reply r = Send("POST", cancel, alice, "{}");
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.body["error"],
            "X-CSRF-Token: missing or not this session's; the page reads it from GET /api/session");
  r = Send("POST", cancel, alice, "{}", {{"X-CSRF-Token", bob_csrf}});
  EXPECT_EQ(r.status, 403) << "another session's CSRF token";
  httplib::Headers forged = Csrf();
  forged.emplace("Origin", "http://evil.example");
  r = Send("POST", cancel, alice, "{}", forged);
  EXPECT_EQ(r.status, 403);
  EXPECT_NE(r.body["error"].get<std::string>().find("Origin: http://evil.example is not this"),
            std::string::npos);
  r = Send("POST", cancel, bob, "{}", {{"X-CSRF-Token", bob_csrf}});
  EXPECT_EQ(r.status, 403);
  EXPECT_EQ(r.body["code"], "PERMISSION_DENIED");
  EXPECT_EQ(r.body["error"], "job_id: user \"bob\" is a viewer and may not cancel " + job);

  const std::string priority = "/api/jobs/" + job + "/priority";
  r = Send("POST", priority, alice, R"({"priority": "high"})", Csrf());
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "priority: required, an integer");
  r = Send("POST", priority, alice, R"({"priority": 500})", Csrf());
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.body["error"], "priority: must be in [-100, 100]");
  r = Send("POST", priority, alice, R"({"priority": 9})", Csrf());
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body["priority"], 9);
  EXPECT_EQ(r.body["owner"], "alice");
  EXPECT_EQ(r.body["can_act"], true);

  r = Send("GET", "/api/jobs?state=JOB_STATE_DONE", alice);
  EXPECT_EQ(r.status, 400);
  EXPECT_NE(r.body["error"].get<std::string>().find("state: \"JOB_STATE_DONE\" is not a job state"),
            std::string::npos);
  r = Send("GET", "/api/jobs?state=JOB_STATE_QUEUED", bob);
  ASSERT_EQ(r.status, 200);
  ASSERT_EQ(r.body["jobs"].size(), 1u) << "a viewer sees alice's job";
  EXPECT_EQ(r.body["jobs"][0]["can_act"], false);
  EXPECT_EQ(Send("GET", "/api/jobs/job-none", alice).body["error"], "job_id: no job \"job-none\"");
  EXPECT_EQ(Send("GET", "/api/jobs/job-none", alice).status, 404);
  EXPECT_EQ(Send("GET", "/api/nothing", alice).status, 404);
  r = Send("GET", "/api/jobs/" + job + "/image", alice);
  EXPECT_EQ(r.status, 409);
  EXPECT_NE(r.body["error"].get<std::string>().find("the image exists once it is COMPLETED"),
            std::string::npos);

  r = Send("POST", cancel, alice, "{}", Csrf());
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body["state"], "JOB_STATE_CANCELLED");
  r = Send("POST", cancel, alice, "{}", Csrf());
  EXPECT_EQ(r.status, 409) << "a job cancelled twice";
  r = Send("POST", "/api/logout", alice, "{}", Csrf());
  EXPECT_EQ(r.status, 204);
  EXPECT_NE(r.set_cookie.find("tilecast_session=; "), std::string::npos) << r.set_cookie;
}

TEST_F(WebServerTest, AJobsEventsAreItsSnapshotThenItsTilesThenItsEnd) {
  StartWithUsers();
  FakeWorker worker(channel_, 4, "join-token");
  ASSERT_FALSE(worker.WaitRegistered().empty());
  const std::string job = Submit(16, 16, 8);  // Four tiles of 8 px.
  const auto tiles = worker.WaitAssigned(4);
  ASSERT_EQ(tiles.size(), 4u);
  worker.SendResult(tiles[0], 0.25f, -1, 100);
  worker.SendResult(tiles[1], 0.5f, -1, 200);
  const absl::Time deadline = absl::Now() + kWait;
  while (Job(job).tiles_done() < 2 && absl::Now() < deadline) {
  }
  // A browser that opens the page now: the stored tiles come in its snapshot or right after.
  const std::string alice = Login("alice-token");
  std::string stream;  // Written by the browser thread until it ends.
  std::atomic<bool> snapshot{false}, ended{false};
  std::thread browser([&] {
    httplib::Client client("127.0.0.1", coordinator_->web_port());
    client.set_read_timeout(20, 0);
    client.Get("/api/jobs/" + job + "/events", {{"Cookie", "tilecast_session=" + alice}},
               [&](const char* data, size_t length) {
                 stream.append(data, length);
                 if (HasWholeEvent(stream, "snapshot")) snapshot = true;
                 if (HasWholeEvent(stream, "end")) ended = true;
                 return !ended;
               });
  });
  // The rest only once the page has its snapshot, so the job is still running when it opens.
  const absl::Time opened_by = absl::Now() + kWait;
  while (!snapshot && absl::Now() < opened_by) absl::SleepFor(absl::Milliseconds(5));
  EXPECT_TRUE(snapshot);
  worker.SendResult(tiles[2], 0.75f, -1, 300);
  worker.SendResult(tiles[3], 1.0f, -1, 400);
  const absl::Time end_by = absl::Now() + kWait;
  while (!ended && absl::Now() < end_by) {
    clock_.Advance(absl::Milliseconds(100));  // Watchers get a message per interval of it.
    absl::SleepFor(absl::Milliseconds(10));
  }
  browser.join();
  ASSERT_TRUE(ended) << stream.substr(0, 2000);

  const std::vector<Event> events = ParseEvents(stream);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.front().name, "snapshot");
  EXPECT_EQ(events.back().name, "end");
  EXPECT_EQ(events.back().data["state"], "JOB_STATE_COMPLETED");
  EXPECT_EQ(events.back().data["can_act"], true);
  EXPECT_EQ(events.front().data["width"], 16);
  EXPECT_EQ(events.front().data["display_width"], 16);
  // The two tiles stored before the page opened came from the replay, with their worker: no
  // finished image had to stand in for anything.
  const Picture live(events, 16, 16);
  for (int i = 0; i < 4; ++i) {
    const auto& r = tiles[size_t(i)].rect();
    EXPECT_EQ(live.at(r.x0(), r.y0()), 0.25f * float(i + 1)) << "tile " << i;
    EXPECT_EQ(live.at(r.x1() - 1, r.y1() - 1), 0.25f * float(i + 1)) << "tile " << i;
  }
  EXPECT_EQ(live.workers, std::set<std::string>{"w-1"});
  EXPECT_EQ(std::count(live.red.begin(), live.red.end(), -1.0f), 0) << "a pixel never painted";

  // A viewer's stream of the same (now finished) job: its status says it may not act.
  const std::string bob = Login("bob-token");
  httplib::Client client("127.0.0.1", coordinator_->web_port());
  client.set_read_timeout(20, 0);
  std::string finished;
  client.Get("/api/jobs/" + job + "/events", {{"Cookie", "tilecast_session=" + bob}},
             [&](const char* data, size_t length) {
               finished.append(data, length);
               return !HasWholeEvent(finished, "end");
             });
  const std::vector<Event> late = ParseEvents(finished);
  ASSERT_GE(late.size(), 2u) << finished.substr(0, 500);
  EXPECT_EQ(late.front().name, "snapshot");
  EXPECT_EQ(late.back().name, "end");
  EXPECT_EQ(late.back().data["can_act"], false);
  // Its tiles were dropped once the image was written: the image stands in, the same picture.
  const Picture again(late, 16, 16);
  EXPECT_EQ(again.red, live.red);
  EXPECT_EQ(again.workers, std::set<std::string>{""});
}

}  // namespace
}  // namespace tilecast::server
