#include "server/web/session_cookie.h"

#include <fcntl.h>
#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace tilecast::server::web {
namespace {

constexpr size_t kNonceBytes = 12;
constexpr size_t kTagBytes = 16;

}  // namespace

absl::StatusOr<std::unique_ptr<SessionSealer>> SessionSealer::FromKeyFile(
    const std::filesystem::path& file) {
  std::unique_ptr<SessionSealer> sealer(new SessionSealer());
  std::array<uint8_t, 2 * kKeyBytes> keys{};
  const auto failed = [&](const std::string& why) {
    return absl::FailedPreconditionError(
        absl::StrCat("web session key ", file.string(), ": ", why));
  };
  std::error_code ec;
  if (!std::filesystem::exists(file, ec)) {
    if (RAND_bytes(keys.data(), int(keys.size())) != 1) return failed("no random bytes");
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
    if (fd < 0) return failed(std::strerror(errno));
    const bool written = ::write(fd, keys.data(), keys.size()) == ssize_t(keys.size());
    const bool synced = ::fsync(fd) == 0;
    ::close(fd);
    if (!written || !synced) return failed("cannot write it");
  } else {
    std::ifstream in(file, std::ios::binary);
    in.read(reinterpret_cast<char*>(keys.data()), std::streamsize(keys.size()));
    if (!in || in.gcount() != std::streamsize(keys.size()) || in.peek() != EOF) {
      return failed(absl::StrCat("must hold exactly ", keys.size(), " bytes"));
    }
  }
  std::memcpy(sealer->seal_key_.data(), keys.data(), kKeyBytes);
  std::memcpy(sealer->csrf_key_.data(), keys.data() + kKeyBytes, kKeyBytes);
  OPENSSL_cleanse(keys.data(), keys.size());
  return sealer;
}

std::string SessionSealer::Seal(const Session& session) const {
  const std::string plain = absl::StrCat(absl::ToUnixSeconds(session.issued), ":", session.token);
  std::vector<uint8_t> out(kNonceBytes + plain.size() + kTagBytes);
  RAND_bytes(out.data(), int(kNonceBytes));
  EVP_CIPHER_CTX* ctx = EVP_CIPHER_CTX_new();
  int len = 0;
  EVP_EncryptInit_ex(ctx, EVP_aes_256_gcm(), nullptr, seal_key_.data(), out.data());
  EVP_EncryptUpdate(ctx, out.data() + kNonceBytes, &len,
                    reinterpret_cast<const uint8_t*>(plain.data()), int(plain.size()));
  EVP_EncryptFinal_ex(ctx, out.data() + kNonceBytes + len, &len);
  EVP_CIPHER_CTX_ctrl(ctx, EVP_CTRL_GCM_GET_TAG, int(kTagBytes),
                      out.data() + kNonceBytes + plain.size());
  EVP_CIPHER_CTX_free(ctx);
  return absl::WebSafeBase64Escape(
      absl::string_view(reinterpret_cast<const char*>(out.data()), out.size()));
}

std::optional<Session> SessionSealer::Unseal(std::string_view cookie, absl::Time now,
                                             absl::Duration max_age) const {
  std::string raw;
  if (cookie.size() > 4096 ||
      !absl::WebSafeBase64Unescape(absl::string_view(cookie.data(), cookie.size()), &raw) ||
      raw.size() < kNonceBytes + kTagBytes) {
    return std::nullopt;
  }
  const size_t text_bytes = raw.size() - kNonceBytes - kTagBytes;
  const auto* bytes = reinterpret_cast<const uint8_t*>(raw.data());
  std::string plain(text_bytes, '\0');
  EVP_CIPHER_CTX* ctx = EVP_CIPHER_CTX_new();
  int len = 0;
  EVP_DecryptInit_ex(ctx, EVP_aes_256_gcm(), nullptr, seal_key_.data(), bytes);
  EVP_DecryptUpdate(ctx, reinterpret_cast<uint8_t*>(plain.data()), &len, bytes + kNonceBytes,
                    int(text_bytes));
  EVP_CIPHER_CTX_ctrl(ctx, EVP_CTRL_GCM_SET_TAG, int(kTagBytes),
                      const_cast<uint8_t*>(bytes + kNonceBytes + text_bytes));
  const bool authentic =
      EVP_DecryptFinal_ex(ctx, reinterpret_cast<uint8_t*>(plain.data()) + len, &len) == 1;
  EVP_CIPHER_CTX_free(ctx);
  if (!authentic) return std::nullopt;
  const size_t colon = plain.find(':');
  int64_t issued = 0;
  if (colon == std::string::npos || !absl::SimpleAtoi(plain.substr(0, colon), &issued)) {
    return std::nullopt;
  }
  Session session{plain.substr(colon + 1), absl::FromUnixSeconds(issued)};
  OPENSSL_cleanse(plain.data(), plain.size());
  if (now - session.issued > max_age || session.issued - now > absl::Minutes(5)) {
    return std::nullopt;
  }
  return session;
}

std::string SessionSealer::CsrfToken(std::string_view cookie) const {
  uint8_t mac[EVP_MAX_MD_SIZE];
  unsigned int mac_len = 0;
  HMAC(EVP_sha256(), csrf_key_.data(), int(csrf_key_.size()),
       reinterpret_cast<const uint8_t*>(cookie.data()), cookie.size(), mac, &mac_len);
  return absl::WebSafeBase64Escape(absl::string_view(reinterpret_cast<const char*>(mac), mac_len));
}

bool SessionSealer::CsrfMatches(std::string_view cookie, std::string_view presented) const {
  const std::string expected = CsrfToken(cookie);
  return presented.size() == expected.size() &&
         CRYPTO_memcmp(presented.data(), expected.data(), expected.size()) == 0;
}

}  // namespace tilecast::server::web
