// The dashboard's sealed session cookie and CSRF token (server/web/session_cookie.h).
#include "server/web/session_cookie.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <vector>

namespace tilecast::server::web {
namespace {

namespace fs = std::filesystem;

class SessionCookieTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("tilecast-session-test-" + std::to_string(getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::unique_ptr<SessionSealer> Sealer(const std::string& name = "key") {
    absl::StatusOr<std::unique_ptr<SessionSealer>> sealer = SessionSealer::FromKeyFile(dir_ / name);
    EXPECT_TRUE(sealer.ok()) << sealer.status();
    return sealer.ok() ? *std::move(sealer) : nullptr;
  }
  fs::path dir_;
};

TEST_F(SessionCookieTest, ASealedSessionOpensUnderTheSameKeyFileOnly) {
  const absl::Time now = absl::FromUnixSeconds(1800000000);
  auto sealer = Sealer();
  const std::string cookie = sealer->Seal({"alice-token", now});
  EXPECT_EQ(cookie.find("alice"), std::string::npos) << "the token is not readable in the cookie";
  std::optional<Session> opened = sealer->Unseal(cookie, now + absl::Hours(1), absl::Hours(12));
  ASSERT_TRUE(opened.has_value());
  EXPECT_EQ(opened->token, "alice-token");
  EXPECT_EQ(opened->issued, now);
  // The key file made the first time is reused (a restarted coordinator keeps its sessions),
  // readable by its owner only.
  struct stat st {};
  ASSERT_EQ(stat((dir_ / "key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_TRUE(Sealer()->Unseal(cookie, now, absl::Hours(12)).has_value());
  EXPECT_FALSE(Sealer("other-key")->Unseal(cookie, now, absl::Hours(12)).has_value());
  // Two seals of one session differ (a fresh nonce each).
  EXPECT_NE(sealer->Seal({"alice-token", now}), cookie);
}

TEST_F(SessionCookieTest, TamperedExpiredAndGarbageCookiesOpenToNothing) {
  const absl::Time now = absl::FromUnixSeconds(1800000000);
  auto sealer = Sealer();
  const std::string cookie = sealer->Seal({"alice-token", now});
  std::string tampered = cookie;
  tampered[tampered.size() / 2] = tampered[tampered.size() / 2] == 'A' ? 'B' : 'A';
  EXPECT_FALSE(sealer->Unseal(tampered, now, absl::Hours(12)).has_value());
  EXPECT_FALSE(sealer->Unseal(cookie, now + absl::Hours(13), absl::Hours(12)).has_value());
  EXPECT_FALSE(sealer->Unseal(cookie, now - absl::Hours(1), absl::Hours(12)).has_value())
      << "a session issued in the future";
  for (const std::string& garbage :
       std::vector<std::string>{"", "x", "!!!!", std::string(5000, 'A')}) {
    EXPECT_FALSE(sealer->Unseal(garbage, now, absl::Hours(12)).has_value()) << garbage;
  }
}

TEST_F(SessionCookieTest, TheCsrfTokenBelongsToOneCookie) {
  auto sealer = Sealer();
  const std::string a = sealer->Seal({"alice-token", absl::Now()});
  const std::string b = sealer->Seal({"alice-token", absl::Now()});
  const std::string token = sealer->CsrfToken(a);
  EXPECT_TRUE(sealer->CsrfMatches(a, token));
  EXPECT_FALSE(sealer->CsrfMatches(b, token)) << "another session's token";
  EXPECT_FALSE(sealer->CsrfMatches(a, ""));
  EXPECT_FALSE(sealer->CsrfMatches(a, token.substr(1)));
  EXPECT_FALSE(Sealer("other-key")->CsrfMatches(a, token));
}

TEST_F(SessionCookieTest, AKeyFileOfTheWrongSizeIsRefusedNamingIt) {
  std::ofstream(dir_ / "short") << "too short";
  absl::StatusOr<std::unique_ptr<SessionSealer>> sealer =
      SessionSealer::FromKeyFile(dir_ / "short");
  ASSERT_FALSE(sealer.ok());
  EXPECT_EQ(sealer.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(sealer.status().message().find((dir_ / "short").string()), std::string::npos);
  EXPECT_NE(sealer.status().message().find("exactly 64 bytes"), std::string::npos);
}

}  // namespace
}  // namespace tilecast::server::web
