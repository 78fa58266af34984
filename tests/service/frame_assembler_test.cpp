#include "server/frame_assembler.h"

#include <gtest/gtest.h>

#include <cstring>

namespace tilecast::server {
namespace {

TEST(FrameAssembler, PastesTilesInPlace) {
  FrameAssembler a(5, 3);
  std::vector<float> tile(2 * 2 * 4);
  for (size_t i = 0; i < tile.size(); ++i) tile[i] = float(i);
  ASSERT_TRUE(a.Paste({3, 1, 5, 3}, tile).ok());
  EXPECT_EQ(a.image().pixel(3, 1)[0], 0.0f);
  EXPECT_EQ(a.image().pixel(4, 1)[0], 4.0f);
  EXPECT_EQ(a.image().pixel(3, 2)[1], 9.0f);
  EXPECT_EQ(a.image().pixel(4, 2)[3], 15.0f);
  EXPECT_EQ(a.image().pixel(2, 1)[0], 0.0f);
  EXPECT_EQ(a.pixels_written(), 4);
}

TEST(FrameAssembler, PastesUnalignedBytes) {
  FrameAssembler a(2, 1);
  std::vector<char> bytes(2 * 4 * sizeof(float) + 1);
  const float values[8] = {1, 2, 3, 4, 5, 6, 7, 8};
  std::memcpy(bytes.data() + 1, values, sizeof(values));
  ASSERT_TRUE(a.PasteBytes({0, 0, 2, 1}, std::span<const char>(bytes).subspan(1)).ok());
  EXPECT_EQ(a.image().pixel(1, 0)[2], 7.0f);
}

TEST(FrameAssembler, RejectsBadRectsAndSizes) {
  FrameAssembler a(4, 4);
  std::vector<float> tile(4 * 4);
  EXPECT_EQ(a.Paste({3, 3, 5, 5}, tile).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(a.Paste({0, 0, 0, 2}, tile).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(a.Paste({0, 0, 2, 1}, tile).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(a.Paste({0, 0, 2, 2}, tile).ok());
  EXPECT_EQ(a.PasteBytes({0, 0, 1, 1}, std::span<const char>("abc", 3)).code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace tilecast::server
