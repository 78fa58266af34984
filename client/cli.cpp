// The `tilecast` command line: submit/watch/fetch against a coordinator, or `render`, which
// runs a coordinator and a worker in this process (same code path, in-process gRPC channels)
// and renders.
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "client/client.h"
#include "client/embedded.h"
#include "common/rpc/logging.h"
#include "common/types/quality_presets.h"
#include "common/types/render_settings.h"
#include "worker/image/image_io.h"

namespace tilecast::client {
namespace {

int Fail(const absl::Status& status) {
  std::cerr << "tilecast: " << status.message() << "\n";
  return 1;
}

bool ParseSize(const std::string& text, JobRequest* r) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c", &w, &x, &h, &extra) != 3 || (x != 'x' && x != 'X') ||
      w < 1 || h < 1) {
    return false;
  }
  r->width = w;
  r->height = h;
  return true;
}

// One line, redrawn in place; only when stderr is a terminal.
void ShowProgress(const Progress& p) {
  static const bool tty = isatty(STDERR_FILENO) == 1;
  if (!tty) return;
  const double frac = p.tiles_total ? double(p.tiles_done) / double(p.tiles_total) : 0.0;
  const int filled = int(frac * 30);
  std::string bar(size_t(filled), '#');
  bar.resize(30, ' ');
  std::string eta = p.eta_seconds >= 0 ? absl::StrFormat("ETA %.1fs", p.eta_seconds) : "ETA -";
  if (p.state == "QUEUED") eta = absl::StrFormat("queued (position %d)", p.queue_position);
  std::fprintf(stderr, "\r[%s] %5.1f%% %lld/%lld tiles %7.2f Mrays/s %-20s", bar.c_str(),
               100 * frac, static_cast<long long>(p.tiles_done),
               static_cast<long long>(p.tiles_total), p.rays_per_second * 1e-6, eta.c_str());
  if (p.state != "QUEUED" && p.state != "RUNNING") std::fprintf(stderr, "\n");
  std::fflush(stderr);
}

struct Common {
  CallOptions call;
  std::string token_file;
  double rpc_timeout_s = 30, wait_timeout_s = 86400, retry_timeout_s = 60;
  absl::Status Finalize() {
    call.rpc_timeout = absl::Seconds(rpc_timeout_s);
    call.wait_timeout = absl::Seconds(wait_timeout_s);
    call.retry.timeout = absl::Seconds(retry_timeout_s);
    // One line per wait, so a user watching a restart sees why nothing moves.
    call.on_retry = [](const absl::Status& status, absl::Duration delay) {
      std::cerr << absl::StrFormat("tilecast: coordinator unavailable (%s); retrying in %.1f s\n",
                                   std::string(status.message()), absl::ToDoubleSeconds(delay));
    };
    if (!token_file.empty()) {
      absl::StatusOr<std::string> token = rpc::ReadSecretFile(token_file, "--token-file");
      if (!token.ok()) return token.status();
      call.security.token = *token;
    } else if (const char* token = std::getenv("TILECAST_TOKEN"); token != nullptr) {
      call.security.token = token;
    }
    if (call.security.insecure_plaintext && call.security.ca_file.empty()) {
      spdlog::warn("event=insecure flag=--insecure-plaintext: talking to {} without TLS",
                   call.coordinator);
    }
    return absl::OkStatus();
  }
};

struct SubmitArgs {
  JobRequest request;
  std::string size;
  std::string tile_precision = "float32";
  std::string filter;  // --filter's name, checked by CLI11 and resolved in PrepareJob.
  std::string out;
  bool detach = false;
  int threads = 0;
  bool verbose = false;
  // render --listen: also serve the embedded coordinator on this TCP address; --web-listen:
  // its dashboard.
  std::string listen, web_listen;
  bool insecure_plaintext = false, no_auth = false;
};

void AddJobFlags(CLI::App* cmd, SubmitArgs* a) {
  cmd->add_option("SCENE", a->request.scene, "Scene JSON file (docs/scene-format.md)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("-o,--output", a->out,
                  "Output image; the extension picks the format "
                  "(.exr keeps linear float; .png .tif .jpg are 8-bit sRGB). Default: "
                  "SCENE's name with .png");
  cmd->add_option("--size", a->size, "Image size WxH in pixels (default: the scene's)");
  // The ranges are the scene format's bounds (which the coordinator enforces too), so --help
  // states the real limits and a bad value fails here, before the scene is uploaded.
  cmd->add_option("--spp", a->request.spp, "Samples per pixel (default: the scene's)")
      ->check(CLI::Range(1, kMaxSpp));
  cmd->add_option("--max-depth", a->request.max_depth, "Bounce limit (default: the scene's)")
      ->check(CLI::Range(0, kMaxDepth));
  cmd->add_option("--tile", a->request.tile_size,
                  "Tile edge in pixels (0: the coordinator's --default-tile)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--light-samples", a->request.light_samples,
                  "Area-light samples per shading point (default: each light's own)")
      ->check(CLI::Range(1, kMaxLightSamples));
  cmd->add_option("--min-ray-weight", a->request.min_ray_weight,
                  "Adaptive depth: reflection and refraction rays weighing less than this in "
                  "their pixel are not traced (0: every ray to --max-depth; default: the "
                  "preset's, else 0)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--quality", a->request.quality,
                  "Quality preset: draft, preview or final (docs/quality-presets.md); it sets "
                  "--spp, --max-depth, --light-samples and --min-ray-weight unless they are "
                  "given")
      ->check([](const std::string& name) -> std::string {
        absl::StatusOr<QualityPreset> preset = FindQualityPreset(name);
        return preset.ok() ? "" : std::string(preset.status().message());
      });
  cmd->add_option("--tile-precision", a->tile_precision,
                  "Tile pixels on the wire: float32 (exact, 16 bytes per pixel) or float16 "
                  "(8 bytes per pixel, relative error <= 2^-11 per channel)")
      ->capture_default_str()
      ->check([](const std::string& name) -> std::string {
        absl::StatusOr<TilePrecision> p = ParseTilePrecision(name, "--tile-precision");
        return p.ok() ? "" : std::string(p.status().message());
      });
  cmd->add_option("--seed", a->request.seed, "Random seed mixed into every pixel")
      ->capture_default_str();
  // The filter flags (docs/scene-format.md#renderfilter); ranges are checked with the filter
  // they end up in (the scene's or --filter's), so the messages can name the type.
  cmd->add_option("--filter", a->filter,
                  absl::StrCat("Pixel reconstruction filter: ", PixelFilterNames(),
                               " (default: the scene's render.filter, else box); it replaces the "
                               "scene's filter with the type's defaults"))
      ->check([](const std::string& name) -> std::string {
        if (PixelFilterFromName(name)) return "";
        return absl::StrCat("unknown filter \"", name, "\"; valid filters are ",
                            PixelFilterNames());
      });
  cmd->add_option("--filter-radius", a->request.filter_radius,
                  absl::StrCat("Filter half-width in pixels, (0, ", kMaxFilterRadius,
                               "]; 0: the type's default (box 0.5, tent 1, gaussian 1.5, "
                               "mitchell 2, lanczos 3)"));
  cmd->add_option("--filter-sigma", a->request.filter_sigma,
                  "Gaussian filter's standard deviation in pixels (default 0.5)");
  cmd->add_option("--filter-b", a->request.filter_b, "Mitchell filter's B, [0, 1] (default 1/3)");
  cmd->add_option("--filter-c", a->request.filter_c, "Mitchell filter's C, [0, 1] (default 1/3)");
}

absl::Status PrepareJob(SubmitArgs* a) {
  if (!a->size.empty() && !ParseSize(a->size, &a->request)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--size: \"", a->size, "\" is not WxH with positive integers (e.g. 640x480)"));
  }
  absl::StatusOr<TilePrecision> precision =
      ParseTilePrecision(a->tile_precision, "--tile-precision");
  if (!precision.ok()) return precision.status();
  a->request.tile_precision = *precision;
  if (!a->filter.empty()) a->request.filter = PixelFilterFromName(a->filter);  // Checked.
  if (a->out.empty()) a->out = a->request.scene.stem().string() + ".png";
  absl::StatusOr<ImageFormat> format = ImageFormatFromPath(a->out);
  if (!format.ok())
    return absl::InvalidArgumentError(absl::StrCat("-o: ", format.status().message()));
  static const char* kNames[] = {"exr", "png", "tiff", "jpeg"};
  a->request.format = kNames[int(*format)];
  return absl::OkStatus();
}

// Submit, follow, fetch: shared by `submit` and `render`.
int SubmitFlow(const CallOptions& call, SubmitArgs& a, bool summary_on_stdout) {
  const absl::Time start = absl::Now();
  absl::StatusOr<Submitted> job = Submit(call, a.request);
  if (!job.ok()) return Fail(job.status());
  if (a.verbose || a.detach) {
    std::cerr << "submitted " << job->job_id << " (" << job->upload.files_uploaded << " of "
              << job->upload.files << " files uploaded, " << job->upload.bytes_uploaded
              << " bytes)\n";
  }
  if (a.detach) {
    std::cout << job->job_id << "\n";
    return 0;
  }
  absl::StatusOr<Progress> last = Watch(call, job->job_id, ShowProgress);
  if (!last.ok()) return Fail(last.status());
  if (last->state != "COMPLETED") {
    return Fail(absl::AbortedError(
        absl::StrCat(job->job_id, " ", last->state, last->error.empty() ? "" : ": ", last->error)));
  }
  if (absl::Status s = FetchImage(call, job->job_id, a.out); !s.ok()) return Fail(s);
  const double secs = absl::ToDoubleSeconds(absl::Now() - start);
  const std::string line =
      absl::StrFormat("%s: %dx%d spp=%d in %.3f s (render %.3f s), %.1f Mrays, %.2f Mrays/s -> %s",
                      job->job_id, job->width, job->height, job->spp, secs, last->elapsed_seconds,
                      double(last->rays) * 1e-6, last->rays_per_second * 1e-6, a.out);
  (summary_on_stdout ? std::cout : std::cerr) << line << std::endl;
  return 0;
}

int RunRender(SubmitArgs& a, const std::string& log_level) {
  rpc::SetupLogging("tilecast", a.verbose ? "info" : log_level);
  if (absl::Status s = PrepareJob(&a); !s.ok()) return Fail(s);
  for (const auto& [flag, address] :
       {std::pair{"--listen", a.listen}, {"--web-listen", a.web_listen}}) {
    if (address.empty()) continue;
    if (!(a.insecure_plaintext && a.no_auth)) {
      return Fail(absl::InvalidArgumentError(
          absl::StrCat("render ", flag,
                       ": the embedded coordinator serves that port without TLS or "
                       "authentication; add --insecure-plaintext --no-auth to accept that, or run "
                       "tilecast-coordinator with TLS and users (docs/security.md)")));
    }
    spdlog::warn(
        "event=insecure flag=--insecure-plaintext,--no-auth: render serves {} in the "
        "clear to anyone who can reach it, who can see and cancel this render",
        address);
  }
  auto service = EmbeddedService::Start(a.threads, {}, a.listen, a.web_listen);
  if (!service.ok()) return Fail(service.status());
  if ((*service)->web_port() != 0) {
    const std::string host = a.web_listen.substr(0, a.web_listen.rfind(':'));
    std::cerr << "tilecast: dashboard at http://" << host << ":" << (*service)->web_port() << "/\n";
  }
  return SubmitFlow((*service)->call(), a, /*summary_on_stdout=*/true);
}

struct HealthArgs {
  std::string address, service;
  rpc::ClientSecurity security;
  double timeout_s = 3;
};

int RunHealth(const HealthArgs& a) {
  // Checked here rather than by MakeChannel, whose message names the coordinator flags.
  if (a.security.ca_file.empty() && !a.security.insecure_plaintext) {
    return Fail(absl::InvalidArgumentError(absl::StrCat(
        "health ", a.address,
        ": no TLS: give --tls-ca FILE (env TILECAST_HEALTH_TLS_CA), or --insecure-plaintext "
        "(env TILECAST_HEALTH_INSECURE_PLAINTEXT) for a plaintext server such as a worker's "
        "--health-listen")));
  }
  absl::StatusOr<std::string> answer =
      CheckHealth(a.address, a.security, a.service, absl::Seconds(a.timeout_s));
  if (!answer.ok()) return Fail(answer.status());
  std::cout << a.address << " " << *answer << "\n";
  return *answer == "SERVING" ? 0 : 1;
}

}  // namespace

int RunCli(int argc, char** argv) {
  CLI::App app{
      "tilecast: distributed tile-based ray casting.\n"
      "  tilecast render SCENE -o OUT          render here (embedded coordinator + worker)\n"
      "  tilecast submit SCENE --coordinator H:P -o OUT   render on a farm"};
  app.require_subcommand(1);
  std::string log_level = "warn";
  app.add_option("--log-level", log_level, "Log level of embedded services and the client")
      ->envname("TILECAST_LOG_LEVEL")
      ->capture_default_str();
  Common common;
  auto add_common = [&](CLI::App* cmd) {
    cmd->add_option("--coordinator", common.call.coordinator, "Coordinator HOST:PORT")
        ->envname("TILECAST_COORDINATOR")
        ->required();
    cmd->add_option("--tls-ca", common.call.security.ca_file,
                    "PEM CA that signed the coordinator's certificate (TLS)")
        ->envname("TILECAST_TLS_CA");
    cmd->add_flag("--insecure-plaintext", common.call.security.insecure_plaintext,
                  "Connect without TLS (token, scenes and images in the clear)")
        ->envname("TILECAST_INSECURE_PLAINTEXT");
    cmd->add_option("--token-file", common.token_file,
                    "File holding your bearer token (or env TILECAST_TOKEN)")
        ->envname("TILECAST_TOKEN_FILE");
    cmd->add_option("--rpc-timeout", common.rpc_timeout_s, "Deadline of each call, seconds")
        ->capture_default_str();
    cmd->add_option("--retry-timeout", common.retry_timeout_s,
                    "Seconds to keep retrying a coordinator that is unavailable (restarting) "
                    "before giving up; 0: no retries")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
  };

  SubmitArgs render_args;
  CLI::App* render =
      app.add_subcommand("render",
                         "Render SCENE on this machine through an "
                         "in-process coordinator and worker (gRPC in-process channels)");
  AddJobFlags(render, &render_args);
  render->add_option("--threads", render_args.threads, "Render threads (0: all cores)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  render->add_flag("-v,--verbose", render_args.verbose, "Log the services' events");
  render->add_option("--listen", render_args.listen,
                     "Also serve the embedded coordinator on HOST:PORT (plaintext, no "
                     "authentication: needs --insecure-plaintext --no-auth)");
  render->add_option("--web-listen", render_args.web_listen,
                     "Serve the web dashboard on HOST:PORT while rendering (plaintext, no "
                     "authentication: needs --insecure-plaintext --no-auth)");
  render->add_flag("--insecure-plaintext", render_args.insecure_plaintext,
                   "With --listen or --web-listen: accept serving without TLS");
  render->add_flag("--no-auth", render_args.no_auth,
                   "With --listen or --web-listen: accept serving without authentication");

  SubmitArgs submit_args;
  CLI::App* submit = app.add_subcommand("submit",
                                        "Upload SCENE (what the coordinator lacks), "
                                        "submit it, show progress and write the image");
  AddJobFlags(submit, &submit_args);
  add_common(submit);
  submit->add_option("--priority", submit_args.request.priority, "-100..100, higher first")
      ->capture_default_str()
      ->check(CLI::Range(-100, 100));
  submit->add_flag("--detach", submit_args.detach, "Print the job id and return at once");
  submit
      ->add_option("--timeout", common.wait_timeout_s,
                   "Give up waiting after this many "
                   "seconds")
      ->capture_default_str();

  std::string job_id, out;
  auto job_cmd = [&](const char* name, const char* help) {
    CLI::App* cmd = app.add_subcommand(name, help);
    add_common(cmd);
    cmd->add_option("JOB", job_id, "Job id (from submit or jobs)")->required();
    return cmd;
  };
  CLI::App* jobs = app.add_subcommand("jobs", "List jobs, newest first");
  add_common(jobs);
  CLI::App* status = job_cmd("status", "Show one job");
  CLI::App* watch = job_cmd("watch", "Follow a job until it ends");
  watch->add_option("--timeout", common.wait_timeout_s, "Seconds")->capture_default_str();
  CLI::App* fetch = job_cmd("fetch", "Download the image of a completed job");
  fetch->add_option("-o,--output", out, "Output file")->required();
  CLI::App* cancel = job_cmd("cancel", "Cancel a queued or running job");
  CLI::App* workers = app.add_subcommand("workers", "List workers and coordinator counters");
  add_common(workers);
  // Its own environment names (TILECAST_HEALTH_*): a container's health check runs with the
  // container's environment, where TILECAST_TLS_CA and friends configure the worker's own
  // connection to the coordinator, not its plaintext --health-listen port.
  HealthArgs health_args;
  CLI::App* health = app.add_subcommand(
      "health",
      "Ask a coordinator, or a worker's --health-listen port, whether it serves "
      "(grpc.health.v1); exit 0 when SERVING, 1 otherwise (container health checks)");
  health->add_option("ADDR", health_args.address, "HOST:PORT")
      ->envname("TILECAST_HEALTH_ADDR")
      ->required();
  health->add_option("--tls-ca", health_args.security.ca_file, "PEM CA that signed its certificate")
      ->envname("TILECAST_HEALTH_TLS_CA");
  health
      ->add_flag("--insecure-plaintext", health_args.security.insecure_plaintext,
                 "Connect without TLS (a worker's --health-listen is plaintext)")
      ->envname("TILECAST_HEALTH_INSECURE_PLAINTEXT");
  health->add_option("--service", health_args.service, "Service name; empty: the whole server");
  health->add_option("--timeout", health_args.timeout_s, "Seconds to wait for the answer")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);

  CLI11_PARSE(app, argc, argv);
  if (render->parsed()) return RunRender(render_args, log_level);
  rpc::SetupLogging("tilecast", log_level);
  if (health->parsed()) return RunHealth(health_args);
  if (absl::Status s = common.Finalize(); !s.ok()) return Fail(s);
  if (submit->parsed()) {
    if (absl::Status s = PrepareJob(&submit_args); !s.ok()) return Fail(s);
    return SubmitFlow(common.call, submit_args, /*summary_on_stdout=*/false);
  }
  absl::StatusOr<std::string> text;
  if (jobs->parsed()) text = ListJobs(common.call);
  if (status->parsed()) text = DescribeJob(common.call, job_id);
  if (workers->parsed()) text = ListWorkers(common.call);
  if (watch->parsed()) {
    absl::StatusOr<Progress> p = Watch(common.call, job_id, ShowProgress);
    if (!p.ok()) return Fail(p.status());
    text = absl::StrFormat("%s %s %lld/%lld tiles%s\n", p->job_id, p->state, p->tiles_done,
                           p->tiles_total, p->error.empty() ? "" : " error=\"" + p->error + "\"");
    if (p->state != "COMPLETED") {
      std::cout << *text;
      return 3;
    }
  }
  if (fetch->parsed()) {
    if (absl::Status s = FetchImage(common.call, job_id, out); !s.ok()) return Fail(s);
    text = absl::StrCat(job_id, " -> ", out, "\n");
  }
  if (cancel->parsed()) {
    absl::StatusOr<Progress> p = Cancel(common.call, job_id);
    if (!p.ok()) return Fail(p.status());
    text = absl::StrCat(job_id, " ", p->state, "\n");
  }
  if (!text.ok()) return Fail(text.status());
  std::cout << *text;
  return 0;
}

}  // namespace tilecast::client
