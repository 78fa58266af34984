// Internal to the coordinator: conversions between its plain types and the tilecast.v1 protos.
#pragma once

#include <google/protobuf/duration.pb.h>
#include <google/protobuf/timestamp.pb.h>

#include <filesystem>
#include <string>

#include "absl/time/time.h"
#include "server/job_table.h"
#include "tilecast/v1/types.pb.h"
#include "worker/image/image_io.h"

namespace tilecast::server {

inline v1::JobState ToProto(JobState s) {
  switch (s) {
    case JobState::kQueued:
      return v1::JOB_STATE_QUEUED;
    case JobState::kRunning:
      return v1::JOB_STATE_RUNNING;
    case JobState::kCompleted:
      return v1::JOB_STATE_COMPLETED;
    case JobState::kFailed:
      return v1::JOB_STATE_FAILED;
    case JobState::kCancelled:
      return v1::JOB_STATE_CANCELLED;
  }
  return v1::JOB_STATE_UNSPECIFIED;
}

inline v1::ImageFormat ToProto(OutputFormat f) {
  switch (f) {
    case OutputFormat::kExr:
      return v1::IMAGE_FORMAT_EXR;
    case OutputFormat::kPng:
      return v1::IMAGE_FORMAT_PNG;
    case OutputFormat::kTiff:
      return v1::IMAGE_FORMAT_TIFF;
    case OutputFormat::kJpeg:
      return v1::IMAGE_FORMAT_JPEG;
  }
  return v1::IMAGE_FORMAT_UNSPECIFIED;
}

inline ImageFormat ToCore(OutputFormat f) {
  switch (f) {
    case OutputFormat::kExr:
      return ImageFormat::kExr;
    case OutputFormat::kPng:
      return ImageFormat::kPng;
    case OutputFormat::kTiff:
      return ImageFormat::kTiff;
    case OutputFormat::kJpeg:
      return ImageFormat::kJpeg;
  }
  return ImageFormat::kExr;
}

inline void SetTime(absl::Time t, google::protobuf::Timestamp* out) {
  const int64_t nanos = absl::ToUnixNanos(t);
  out->set_seconds(nanos / 1'000'000'000);
  out->set_nanos(int32_t(nanos % 1'000'000'000));
}

inline void SetDuration(absl::Duration d, google::protobuf::Duration* out) {
  const int64_t nanos = absl::ToInt64Nanoseconds(d);
  out->set_seconds(nanos / 1'000'000'000);
  out->set_nanos(int32_t(nanos % 1'000'000'000));
}

// A bundle path must stay inside the bundle folder.
inline bool IsSafeRelativePath(const std::string& p) {
  if (p.empty() || p.front() == '/' || p.find('\\') != std::string::npos) return false;
  for (const auto& part : std::filesystem::path(p)) {
    if (part == ".." || part == ".") return false;
  }
  return true;
}

}  // namespace tilecast::server
