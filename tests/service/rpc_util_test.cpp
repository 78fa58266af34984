// Conversions between the core's types and the wire messages: every field survives the trip.
#include "proto/rpc_util.h"

#include <gtest/gtest.h>

namespace tilecast::rpc {
namespace {

TEST(RpcUtil, RenderStatsRoundTripKeepsEveryCount) {
  RenderStats stats;
  // Distinct values, so that a swapped or dropped field shows.
  stats.primary_rays = 11;
  stats.shadow_rays = 22;
  stats.secondary_rays = 33;
  stats.clamped_samples = 44;
  v1::RayStats wire;
  ToProto(stats, &wire);
  EXPECT_EQ(wire.primary_rays(), 11u);
  EXPECT_EQ(wire.shadow_rays(), 22u);
  EXPECT_EQ(wire.secondary_rays(), 33u);
  EXPECT_EQ(wire.clamped_samples(), 44u);
  const RenderStats back = FromProto(wire);
  EXPECT_EQ(back.primary_rays, 11u);
  EXPECT_EQ(back.shadow_rays, 22u);
  EXPECT_EQ(back.secondary_rays, 33u);
  EXPECT_EQ(back.clamped_samples, 44u);
}

}  // namespace
}  // namespace tilecast::rpc
