// JobStore on SQLite (Debian's libsqlite3): one file, WAL mode so that the finisher's reads of a
// large job's tiles run beside the writes of the others, incremental auto-vacuum so that space
// freed by finished jobs goes back to the file system.
//
// Schema (version 1):
//   meta(key PRIMARY KEY, value)                 schema_version, last_worker_number
//   jobs(number INTEGER PRIMARY KEY AUTOINCREMENT, owner, request_id, record BLOB)
//        record: tilecast.store.v1.StoredJob; AUTOINCREMENT never hands out a number twice.
//   tiles(job, tile, x0, y0, x1, y1, worker, rays BLOB, pixels BLOB, PRIMARY KEY (job, tile))
//   blob_users(digest, user, PRIMARY KEY (digest, user))
#include <sqlite3.h>

#include <functional>
#include <map>
#include <mutex>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/sync/sync.h"
#include "common/wire/wire.h"
#include "server/job_store.h"
#include "tilecast/store/v1/stored_job.pb.h"

namespace tilecast::server {
namespace {

namespace fs = std::filesystem;

constexpr int kSchemaVersion = 1;

constexpr const char* kSchema = R"sql(
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS jobs (
  number INTEGER PRIMARY KEY AUTOINCREMENT,
  owner TEXT NOT NULL,
  request_id TEXT NOT NULL,
  record BLOB NOT NULL);
CREATE UNIQUE INDEX IF NOT EXISTS jobs_by_request ON jobs (owner, request_id)
  WHERE request_id <> '';
CREATE TABLE IF NOT EXISTS tiles (
  job INTEGER NOT NULL,
  tile INTEGER NOT NULL,
  x0 INTEGER NOT NULL, y0 INTEGER NOT NULL, x1 INTEGER NOT NULL, y1 INTEGER NOT NULL,
  worker TEXT NOT NULL,
  rays BLOB NOT NULL,
  pixels BLOB NOT NULL,
  PRIMARY KEY (job, tile));
CREATE INDEX IF NOT EXISTS tiles_in_row_order ON tiles (job, y0, x0);
CREATE TABLE IF NOT EXISTS blob_users (
  digest TEXT NOT NULL, user TEXT NOT NULL, PRIMARY KEY (digest, user)) WITHOUT ROWID;
)sql";

// One prepared statement; reset (and its bindings cleared) when it goes out of use.
class Statement {
 public:
  Statement() = default;
  Statement(sqlite3* db, const char* sql) {
    rc_ = sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr);
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(Statement&& other) noexcept
      : stmt_(std::exchange(other.stmt_, nullptr)), rc_(other.rc_) {}
  Statement& operator=(Statement&& other) noexcept {
    std::swap(stmt_, other.stmt_);
    rc_ = other.rc_;
    return *this;
  }
  bool ok() const { return rc_ == SQLITE_OK && stmt_ != nullptr; }
  sqlite3_stmt* get() const { return stmt_; }
  void Reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }

 private:
  sqlite3_stmt* stmt_ = nullptr;
  int rc_ = SQLITE_ERROR;
};

// Resets a cached statement on every way out of the function that used it.
struct ResetOnExit {
  Statement& statement;
  ~ResetOnExit() { statement.Reset(); }
};

void BindText(sqlite3_stmt* s, int i, std::string_view text) {
  sqlite3_bind_text(s, i, text.data(), int(text.size()), SQLITE_TRANSIENT);
}
void BindBlob(sqlite3_stmt* s, int i, std::string_view bytes) {
  // An empty blob must still be a blob, not NULL (NOT NULL columns).
  sqlite3_bind_blob(s, i, bytes.empty() ? "" : bytes.data(), int(bytes.size()), SQLITE_TRANSIENT);
}
std::string_view ColumnBytes(sqlite3_stmt* s, int i) {
  const void* data = sqlite3_column_blob(s, i);
  return {static_cast<const char*>(data), size_t(sqlite3_column_bytes(s, i))};
}

store::v1::StoredJob ToStored(const JobRecord& job) {
  store::v1::StoredJob s;
  s.set_id(job.id);
  s.set_owner(job.owner);
  s.set_request_id(job.request_id);
  s.set_bundle_digest(job.spec.bundle_digest);
  s.set_scene_path(job.spec.scene_path);
  for (const BundleFileRef& f : job.spec.files) {
    v1::BundleFile* file = s.add_files();
    file->set_path(f.path);
    file->set_digest(f.digest);
    file->set_size_bytes(f.size_bytes);
  }
  *s.mutable_settings() = wire::ToProto(job.spec.settings);
  s.set_tile_size(job.spec.tile_size);
  s.mutable_tile_plan()->Reserve(int(job.spec.tile_plan.size() * 4));
  for (const TileRect& t : job.spec.tile_plan) {
    for (int v : {t.x0, t.y0, t.x1, t.y1}) s.add_tile_plan(v);
  }
  s.set_priority(job.spec.priority);
  s.set_format(wire::ToProto(job.spec.format));
  s.set_tile_precision(wire::ToProto(job.spec.tile_precision));
  s.set_label(job.spec.label);
  s.set_state(wire::ToProto(job.state));
  s.set_error(job.error);
  auto set_time = [](absl::Time t, google::protobuf::Timestamp* out) {
    if (t != absl::InfinitePast()) *out = wire::ToProto(t);
  };
  set_time(job.create_time, s.mutable_create_time());
  if (job.start_time != absl::InfinitePast()) set_time(job.start_time, s.mutable_start_time());
  if (job.end_time != absl::InfinitePast()) set_time(job.end_time, s.mutable_end_time());
  s.set_tiles_total(job.tiles_total);
  s.set_tiles_done(job.tiles_done);
  *s.mutable_rays() = wire::ToProto(job.rays);
  for (const auto& [worker, tiles] : job.worker_tiles) (*s.mutable_worker_tiles())[worker] = tiles;
  s.set_worker_failures(job.worker_failures);
  s.set_first_worker_failure(job.first_worker_failure);
  s.set_image_path(job.image_path);
  s.set_image_size_bytes(job.image_size_bytes);
  return s;
}

absl::Status FromStored(const store::v1::StoredJob& s, JobRecord* job) {
  job->id = s.id();
  job->owner = s.owner();
  job->request_id = s.request_id();
  job->spec.bundle_digest = s.bundle_digest();
  job->spec.scene_path = s.scene_path();
  for (const v1::BundleFile& f : s.files()) {
    job->spec.files.push_back({f.path(), f.digest(), f.size_bytes()});
  }
  job->spec.settings = wire::FromProto(s.settings());
  job->spec.tile_size = s.tile_size();
  job->spec.priority = s.priority();
  absl::StatusOr<ImageFormat> format = wire::FromProto(s.format());
  absl::StatusOr<TilePrecision> precision = wire::FromProto(s.tile_precision());
  absl::StatusOr<JobState> state = wire::FromProto(s.state());
  if (!format.ok() || !precision.ok() || !state.ok() || job->spec.tile_size < 1 ||
      s.tile_plan_size() % 4 != 0) {
    return absl::DataLossError(absl::StrCat("job ", s.id(), ": stored record is damaged"));
  }
  job->spec.format = *format;
  job->spec.tile_plan.reserve(size_t(s.tile_plan_size() / 4));
  for (int i = 0; i + 3 < s.tile_plan_size(); i += 4) {
    job->spec.tile_plan.push_back(
        {s.tile_plan(i), s.tile_plan(i + 1), s.tile_plan(i + 2), s.tile_plan(i + 3)});
  }
  job->spec.tile_precision = *precision;
  job->spec.label = s.label();
  job->state = *state;
  job->error = s.error();
  auto time = [](bool has, const google::protobuf::Timestamp& t) {
    return has ? wire::FromProto(t) : absl::InfinitePast();
  };
  job->create_time = time(s.has_create_time(), s.create_time());
  job->start_time = time(s.has_start_time(), s.start_time());
  job->end_time = time(s.has_end_time(), s.end_time());
  job->tiles_total = s.tiles_total();
  job->tiles_done = s.tiles_done();
  job->rays = wire::FromProto(s.rays());
  for (const auto& [worker, tiles] : s.worker_tiles()) job->worker_tiles[worker] = tiles;
  job->worker_failures = s.worker_failures();
  job->first_worker_failure = s.first_worker_failure();
  job->image_path = s.image_path();
  job->image_size_bytes = s.image_size_bytes();
  return absl::OkStatus();
}

class SqliteJobStore final : public JobStore {
 public:
  SqliteJobStore(fs::path file, sqlite3* db) : file_(std::move(file)), db_(db) {}
  ~SqliteJobStore() override {
    {
      MutexLock lock(&mu_);
      statements_.clear();
    }
    sqlite3_close_v2(db_);
  }

  absl::Status Prepare() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    char* message = nullptr;
    if (sqlite3_exec(db_, kSchema, nullptr, nullptr, &message) != SQLITE_OK) {
      std::string text = message != nullptr ? message : sqlite3_errmsg(db_);
      sqlite3_free(message);
      return absl::FailedPreconditionError(
          absl::StrCat("job store ", file_.string(), ": creating tables: ", text));
    }
    Statement version(db_, "SELECT value FROM meta WHERE key = 'schema_version'");
    if (!version.ok()) return Error("reading the schema version");
    if (sqlite3_step(version.get()) == SQLITE_ROW) {
      const int64_t found = sqlite3_column_int64(version.get(), 0);
      if (found != kSchemaVersion) {
        return absl::FailedPreconditionError(
            absl::StrCat("job store ", file_.string(), ": schema version ", found,
                         ", this coordinator reads version ", kSchemaVersion));
      }
    } else {
      Statement insert(db_, "INSERT INTO meta (key, value) VALUES ('schema_version', ?1)");
      if (!insert.ok()) return Error("writing the schema version");
      sqlite3_bind_int(insert.get(), 1, kSchemaVersion);
      if (sqlite3_step(insert.get()) != SQLITE_DONE) return Error("writing the schema version");
    }
    return absl::OkStatus();
  }

  absl::StatusOr<uint64_t> InsertJob(const JobRecord& job) override ABSL_LOCKS_EXCLUDED(mu_) {
    const std::string record = ToStored(job).SerializeAsString();
    MutexLock lock(&mu_);
    Statement& s = Cached("INSERT INTO jobs (owner, request_id, record) VALUES (?1, ?2, ?3)");
    ResetOnExit reset{s};
    BindText(s.get(), 1, job.owner);
    BindText(s.get(), 2, job.request_id);
    BindBlob(s.get(), 3, record);
    const int rc = sqlite3_step(s.get());
    if (rc == SQLITE_CONSTRAINT) {
      return absl::AlreadyExistsError(
          absl::StrCat("request_id: \"", job.request_id, "\" was already used by this user"));
    }
    if (rc != SQLITE_DONE) return Error("storing a new job");
    return uint64_t(sqlite3_last_insert_rowid(db_));
  }

  absl::Status UpdateJob(const JobRecord& job) override ABSL_LOCKS_EXCLUDED(mu_) {
    const std::string record = ToStored(job).SerializeAsString();
    MutexLock lock(&mu_);
    Statement& s = Cached("UPDATE jobs SET record = ?2 WHERE number = ?1");
    ResetOnExit reset{s};
    sqlite3_bind_int64(s.get(), 1, int64_t(job.number));
    BindBlob(s.get(), 2, record);
    if (sqlite3_step(s.get()) != SQLITE_DONE) return Error("updating a job");
    if (sqlite3_changes(db_) != 1) {
      return absl::NotFoundError(absl::StrCat("job store ", file_.string(), ": no job ", job.id));
    }
    return absl::OkStatus();
  }

  absl::Status PutTiles(uint64_t job, std::span<const StoredTile> tiles) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    if (tiles.empty()) return absl::OkStatus();
    std::vector<std::string> rays;
    rays.reserve(tiles.size());
    for (const StoredTile& t : tiles) rays.push_back(wire::ToProto(t.rays).SerializeAsString());
    MutexLock lock(&mu_);
    if (absl::Status begin = ExecLocked("BEGIN IMMEDIATE"); !begin.ok()) return begin;
    Statement& s = Cached(
        "INSERT OR IGNORE INTO tiles (job, tile, x0, y0, x1, y1, worker, rays, pixels) "
        "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9)");
    for (size_t i = 0; i < tiles.size(); ++i) {
      const StoredTile& t = tiles[i];
      ResetOnExit reset{s};
      sqlite3_bind_int64(s.get(), 1, int64_t(job));
      sqlite3_bind_int(s.get(), 2, t.index);
      sqlite3_bind_int(s.get(), 3, t.rect.x0);
      sqlite3_bind_int(s.get(), 4, t.rect.y0);
      sqlite3_bind_int(s.get(), 5, t.rect.x1);
      sqlite3_bind_int(s.get(), 6, t.rect.y1);
      BindText(s.get(), 7, t.worker_id);
      BindBlob(s.get(), 8, rays[i]);
      BindBlob(s.get(), 9, t.pixels);
      if (sqlite3_step(s.get()) != SQLITE_DONE) {
        absl::Status error = Error("storing tiles");
        (void)ExecLocked("ROLLBACK");
        return error;
      }
    }
    if (absl::Status commit = ExecLocked("COMMIT"); !commit.ok()) {
      (void)ExecLocked("ROLLBACK");
      return commit;
    }
    return absl::OkStatus();
  }

  absl::Status ReadTiles(uint64_t job, const TileRowFunction& row) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    return WithReader("SELECT x0, y0, x1, y1, pixels FROM tiles WHERE job = ?1 ORDER BY y0, x0",
                      [&](sqlite3_stmt* s) -> absl::Status {
                        sqlite3_bind_int64(s, 1, int64_t(job));
                        int rc;
                        while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
                          const TileRect rect{sqlite3_column_int(s, 0), sqlite3_column_int(s, 1),
                                              sqlite3_column_int(s, 2), sqlite3_column_int(s, 3)};
                          absl::Status status = row(rect, ColumnBytes(s, 4));
                          if (!status.ok()) return status;
                        }
                        return rc == SQLITE_DONE ? absl::OkStatus() : kStepFailed;
                      });
  }

  absl::StatusOr<bool> ReadTilePage(uint64_t job, int32_t after_index, int64_t max_bytes,
                                    const TilePageFunction& tile) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    bool more = false;
    absl::Status status = WithReader(
        "SELECT tile, x0, y0, x1, y1, worker, pixels FROM tiles WHERE job = ?1 AND tile > ?2 "
        "ORDER BY tile",
        [&](sqlite3_stmt* s) -> absl::Status {
          sqlite3_bind_int64(s, 1, int64_t(job));
          sqlite3_bind_int(s, 2, after_index);
          int64_t bytes = 0;
          int rc;
          while ((rc = sqlite3_step(s)) == SQLITE_ROW) {
            if (bytes >= max_bytes) {
              more = true;
              return absl::OkStatus();
            }
            const TileRect rect{sqlite3_column_int(s, 1), sqlite3_column_int(s, 2),
                                sqlite3_column_int(s, 3), sqlite3_column_int(s, 4)};
            const std::string_view pixels = ColumnBytes(s, 6);
            tile(sqlite3_column_int(s, 0), rect, ColumnBytes(s, 5), pixels);
            bytes += int64_t(pixels.size());
          }
          return rc == SQLITE_DONE ? absl::OkStatus() : kStepFailed;
        });
    if (!status.ok()) return status;
    return more;
  }

  absl::Status DeleteTiles(uint64_t job) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    Statement& s = Cached("DELETE FROM tiles WHERE job = ?1");
    ResetOnExit reset{s};
    sqlite3_bind_int64(s.get(), 1, int64_t(job));
    if (sqlite3_step(s.get()) != SQLITE_DONE) return Error("deleting tiles");
    return absl::OkStatus();
  }

  absl::Status DeleteJob(uint64_t job) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    if (absl::Status begin = ExecLocked("BEGIN IMMEDIATE"); !begin.ok()) return begin;
    for (const char* sql :
         {"DELETE FROM tiles WHERE job = ?1", "DELETE FROM jobs WHERE number = ?1"}) {
      Statement& s = Cached(sql);
      ResetOnExit reset{s};
      sqlite3_bind_int64(s.get(), 1, int64_t(job));
      if (sqlite3_step(s.get()) != SQLITE_DONE) {
        absl::Status error = Error("deleting a job");
        (void)ExecLocked("ROLLBACK");
        return error;
      }
    }
    return ExecLocked("COMMIT");
  }

  absl::StatusOr<std::vector<RecoveredJob>> LoadJobs() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    std::vector<RecoveredJob> jobs;
    std::map<uint64_t, size_t> unfinished;  // Number -> index in `jobs`.
    {
      Statement s(db_, "SELECT number, record FROM jobs ORDER BY number");
      if (!s.ok()) return Error("reading jobs");
      int rc;
      while ((rc = sqlite3_step(s.get())) == SQLITE_ROW) {
        store::v1::StoredJob stored;
        const std::string_view bytes = ColumnBytes(s.get(), 1);
        if (!stored.ParseFromArray(bytes.data(), int(bytes.size()))) {
          return absl::DataLossError(absl::StrCat("job store ", file_.string(), ": job number ",
                                                  sqlite3_column_int64(s.get(), 0),
                                                  " cannot be parsed"));
        }
        RecoveredJob& job = jobs.emplace_back();
        job.record.number = uint64_t(sqlite3_column_int64(s.get(), 0));
        if (absl::Status parsed = FromStored(stored, &job.record); !parsed.ok()) return parsed;
        if (!IsTerminal(job.record.state)) {
          job.record.tiles_done = 0;
          job.record.rays = {};
          job.record.worker_tiles.clear();
          unfinished.emplace(job.record.number, jobs.size() - 1);
        }
      }
      if (rc != SQLITE_DONE) return Error("reading jobs");
    }
    std::vector<uint64_t> stale;  // Jobs that ended (or are gone) but whose tiles are left.
    {
      Statement s(db_, "SELECT job, tile, worker, rays FROM tiles ORDER BY job, tile");
      if (!s.ok()) return Error("reading tiles");
      int rc;
      while ((rc = sqlite3_step(s.get())) == SQLITE_ROW) {
        const uint64_t number = uint64_t(sqlite3_column_int64(s.get(), 0));
        auto it = unfinished.find(number);
        if (it == unfinished.end()) {
          if (stale.empty() || stale.back() != number) stale.push_back(number);
          continue;
        }
        RecoveredJob& job = jobs[it->second];
        job.stored_tiles.push_back(sqlite3_column_int(s.get(), 1));
        v1::RayStats rays;
        const std::string_view bytes = ColumnBytes(s.get(), 3);
        if (rays.ParseFromArray(bytes.data(), int(bytes.size()))) {
          job.record.rays += wire::FromProto(rays);
        }
        ++job.record.tiles_done;
        ++job.record.worker_tiles[std::string(ColumnBytes(s.get(), 2))];
      }
      if (rc != SQLITE_DONE) return Error("reading tiles");
    }
    // A coordinator stopped between a job's end and the purge of its tiles left them behind.
    for (uint64_t number : stale) {
      Statement& s = Cached("DELETE FROM tiles WHERE job = ?1");
      ResetOnExit reset{s};
      sqlite3_bind_int64(s.get(), 1, int64_t(number));
      if (sqlite3_step(s.get()) != SQLITE_DONE) return Error("deleting stale tiles");
    }
    return jobs;
  }

  absl::Status AddBlobUser(const std::string& digest, const std::string& user) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    Statement& s = Cached("INSERT OR IGNORE INTO blob_users (digest, user) VALUES (?1, ?2)");
    ResetOnExit reset{s};
    BindText(s.get(), 1, digest);
    BindText(s.get(), 2, user);
    if (sqlite3_step(s.get()) != SQLITE_DONE) return Error("storing an upload's owner");
    return absl::OkStatus();
  }

  absl::StatusOr<std::vector<std::pair<std::string, std::string>>> LoadBlobUsers() override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    std::vector<std::pair<std::string, std::string>> users;
    Statement s(db_, "SELECT digest, user FROM blob_users");
    if (!s.ok()) return Error("reading upload owners");
    int rc;
    while ((rc = sqlite3_step(s.get())) == SQLITE_ROW) {
      users.emplace_back(std::string(ColumnBytes(s.get(), 0)),
                         std::string(ColumnBytes(s.get(), 1)));
    }
    if (rc != SQLITE_DONE) return Error("reading upload owners");
    return users;
  }

  absl::StatusOr<uint64_t> NextWorkerNumber() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    Statement& s = Cached(
        "INSERT INTO meta (key, value) VALUES ('last_worker_number', 1) "
        "ON CONFLICT (key) DO UPDATE SET value = value + 1 RETURNING value");
    ResetOnExit reset{s};
    if (sqlite3_step(s.get()) != SQLITE_ROW) return Error("numbering a worker");
    return uint64_t(sqlite3_column_int64(s.get(), 0));
  }

  absl::Status Compact() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return ExecLocked("PRAGMA incremental_vacuum");
  }

 private:
  // What a WithReader body returns when sqlite3_step failed; WithReader adds the reason.
  static inline const absl::Status kStepFailed = absl::InternalError("step");

  // Runs `body` on `sql` prepared on a connection of its own: WAL lets it read a consistent
  // snapshot while tiles of other jobs keep being written on the main connection.
  absl::Status WithReader(const char* sql,
                          const std::function<absl::Status(sqlite3_stmt*)>& body) const {
    sqlite3* reader = nullptr;
    if (sqlite3_open_v2(file_.string().c_str(), &reader, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX,
                        nullptr) != SQLITE_OK) {
      std::string text = reader != nullptr ? sqlite3_errmsg(reader) : "out of memory";
      sqlite3_close_v2(reader);
      return absl::UnavailableError(
          absl::StrCat("job store ", file_.string(), ": opening a reader: ", text));
    }
    sqlite3_busy_timeout(reader, 10000);
    absl::Status status;
    {
      Statement s(reader, sql);
      status = s.ok() ? body(s.get()) : kStepFailed;
      if (status == kStepFailed) {
        status = absl::InternalError(absl::StrCat("job store ", file_.string(),
                                                  ": reading tiles: ", sqlite3_errmsg(reader)));
      }
    }
    sqlite3_close_v2(reader);
    return status;
  }

  absl::Status Error(const std::string& doing) const {
    const int code = sqlite3_errcode(db_);
    const std::string text =
        absl::StrCat("job store ", file_.string(), ": ", doing, ": ", sqlite3_errmsg(db_));
    if (code == SQLITE_FULL) return absl::ResourceExhaustedError(text);
    if (code == SQLITE_BUSY || code == SQLITE_LOCKED) return absl::UnavailableError(text);
    return absl::InternalError(text);
  }

  absl::Status ExecLocked(const char* sql) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    if (sqlite3_exec(db_, sql, nullptr, nullptr, nullptr) != SQLITE_OK) {
      return Error(sql);
    }
    return absl::OkStatus();
  }

  // Statements are compiled once per connection and kept.
  Statement& Cached(const char* sql) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    auto it = statements_.find(sql);
    if (it == statements_.end()) it = statements_.emplace(sql, Statement(db_, sql)).first;
    return it->second;
  }

  const fs::path file_;
  sqlite3* const db_;
  Mutex mu_;
  std::map<std::string, Statement> statements_ ABSL_GUARDED_BY(mu_);
};

}  // namespace

absl::StatusOr<std::unique_ptr<JobStore>> OpenSqliteJobStore(const fs::path& file, StoreSync sync) {
  sqlite3* db = nullptr;
  const int rc =
      sqlite3_open_v2(file.string().c_str(), &db,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (rc != SQLITE_OK) {
    std::string text = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(rc);
    sqlite3_close_v2(db);
    return absl::FailedPreconditionError(
        absl::StrCat("job store ", file.string(), ": cannot open: ", text));
  }
  sqlite3_busy_timeout(db, 10000);
  // auto_vacuum only takes effect on a new database (before the first table is created).
  // kNone keeps the rollback journal in memory (not OFF: transactions still roll back).
  const char* journal_mode = sync == StoreSync::kNone ? "MEMORY" : "WAL";
  const char* synchronous = sync == StoreSync::kFull   ? "FULL"
                            : sync == StoreSync::kNone ? "OFF"
                                                       : "NORMAL";
  const std::string pragmas =
      absl::StrCat("PRAGMA auto_vacuum = INCREMENTAL; PRAGMA journal_mode = ", journal_mode,
                   "; PRAGMA journal_size_limit = 67108864; PRAGMA synchronous = ", synchronous,
                   "; PRAGMA foreign_keys = OFF;");
  char* message = nullptr;
  if (sqlite3_exec(db, pragmas.c_str(), nullptr, nullptr, &message) != SQLITE_OK) {
    std::string text = message != nullptr ? message : sqlite3_errmsg(db);
    sqlite3_free(message);
    sqlite3_close_v2(db);
    // "file is not a database" ends up here.
    return absl::FailedPreconditionError(absl::StrCat("job store ", file.string(), ": ", text));
  }
  auto store = std::make_unique<SqliteJobStore>(file, db);
  if (absl::Status prepared = store->Prepare(); !prepared.ok()) return prepared;
  return store;
}

}  // namespace tilecast::server
