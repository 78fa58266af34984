// Ray/sphere intersection in double precision with the stable discriminant and roots of
// Ray Tracing Gems ch. 7 (Haines, Guenther, Akenine-Moeller); see shared/notes/numerics.md §2.
// Accurate from distance/radius 1 to well beyond 1e7, where float formulations (including
// Embree's native spheres) break down.
#pragma once

#include <cmath>
#include <glm/glm.hpp>
#include <limits>

namespace tilecast {

namespace sphere_detail {

enum class Query { kNearestRoot, kAnyRoot };

// The roots of a ray with a sphere from the ray's closest approach to the centre, `distance`
// (the foot of the perpendicular, as SolveSphere computes it): the discriminant, the stable
// roots, and the nearest of them in (t_min, t_max), or a negative value. a = |dir|^2,
// b = f . dir, c = |f|^2 - radius^2.
[[gnu::always_inline]] inline double NearestRootInRange(double a, double b, double c,
                                                        double distance, double radius,
                                                        double t_min, double t_max) {
  const double discriminant = a * (radius - distance) * (radius + distance);
  if (discriminant < 0.0) return -1.0;
  // Numerically stable roots: never subtract nearly equal numbers.
  const double q = -(b + std::copysign(std::sqrt(discriminant), b));
  double t0 = q / a;
  double t1 = q != 0.0 ? c / q : t0;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 > t_min && t0 < t_max) return t0;
  if (t1 > t_min && t1 < t_max) return t1;
  return -1.0;
}

// Both questions a ray asks of a sphere, solved the same way: the nearest root in
// (t_min, t_max), or a negative value; or, for kAnyRoot, any value >= 0 exactly when there is a
// root there (the nearest one, or a t that proves one exists).
// Inlined into its callers (the intersection callbacks, hot), as a plain inline function was.
template <Query kQuery>
[[gnu::always_inline]] inline double SolveSphere(const glm::dvec3& f, const glm::dvec3& dir,
                                                 double radius, double t_min, double t_max) {
  const double a = glm::dot(dir, dir);
  if (!(a > 0.0)) return -1.0;
  const double b = glm::dot(f, dir);  // Half of the textbook b.
  const double f2 = glm::dot(f, f);
  const double c = f2 - radius * radius;
  // A ray from outside the sphere (c > 0) that moves away from its centre (b > 0) has both
  // roots at t <= 0: the code below would find q < 0, so q/a <= 0 and c/q <= 0, and return a
  // miss. Deciding that here, on the same c and b, skips its division and two square roots for
  // every ray leaving a sphere outwards (each enters that sphere's bounding box), and gives the
  // same answer bit for bit.
  if (c > 0.0 && b > 0.0 && t_min >= 0.0) return -1.0;
  // A clear miss needs no square root: with the squared distance of the ray from the centre
  // above radius^2 by far more than their rounding, the discriminant below is negative anyway.
  // (Embree calls a sphere's callback for every ray that enters its bounding box, a fifth or
  // more of which miss the sphere.) Not for a radius whose square is subnormal or zero, where
  // that margin does not hold.
  const double radius2 = radius * radius;
  const double miss_threshold = radius2 * (1.0 + 1e-9);
  const bool normal_radius = radius2 >= std::numeric_limits<double>::min();
  // First without a division: |f x dir|^2 = a * distance^2, each within ~17 u |f|^2 a of the
  // other's true value, and the distance2 below within ~23 u |f|^2 (u = 2^-53), so a margin of
  // 1e-13 |f|^2 (20 times their sum) makes this exit only where the one below would take it
  // too: the same answers, bit for bit. Only where a * threshold is a normal number, so that
  // those relative bounds hold.
  if (normal_radius) {
    const glm::dvec3 cross = glm::cross(f, dir);
    const double bound = a * (miss_threshold + 1e-13 * f2);
    if (bound >= 0x1p-960 && glm::dot(cross, cross) > bound) return -1.0;
  }
  // Discriminant from the foot of the perpendicular from the centre onto the ray: the vector
  // f - (b/a) dir has error ~u*|f| rather than the ~u*|f|^2 of b*b - a*c.
  const double closest_t = -(b / a);  // Where the ray passes closest to the centre.
  const glm::dvec3 perpendicular = f + closest_t * dir;
  const double distance2 = glm::dot(perpendicular, perpendicular);
  if (normal_radius && distance2 > miss_threshold) return -1.0;
  if constexpr (kQuery == Query::kAnyRoot) {
    // Surely a root in range, with neither square root: a ray from outside (c > 0) towards the
    // centre (b < 0) whose closest approach is well inside the sphere (distance^2 < 0.999 r^2)
    // and before t_max enters the sphere in (0, closest_t). The code below would find that
    // root: within |f| < 1000 r its roots are good to ~1e-6 relative, and the root lies at least
    // 0.03 r / |dir| before closest_t. So a shadow ray that a sphere blocks is answered here
    // with the same answer.
    if (t_min <= 0.0 && c > radius2 * 0x1p-60 && b < 0.0 && normal_radius && f2 < 1e6 * radius2 &&
        distance2 < radius2 * (1.0 - 1e-3) && closest_t < t_max * (1.0 - 1e-6)) {
      return closest_t;
    }
  }
  return NearestRootInRange(a, b, c, std::sqrt(distance2), radius, t_min, t_max);
}

}  // namespace sphere_detail

// Returns the smallest root t in (t_min, t_max) of |f + t*dir| = radius, where f is the ray's
// origin relative to the sphere's centre, or a negative value when there is none. `dir` need
// not be normalised; t is in units of |dir|. Taking f rather than the origin lets a caller
// that knows the origin relative to the centre more exactly than in render space (a ray
// leaving a sphere far from the camera) pass it without the cancellation of origin - center.
[[gnu::always_inline]] inline double IntersectSphereFrom(const glm::dvec3& f, const glm::dvec3& dir,
                                                         double radius, double t_min,
                                                         double t_max) {
  return sphere_detail::SolveSphere<sphere_detail::Query::kNearestRoot>(f, dir, radius, t_min,
                                                                        t_max);
}

// Whether the ray meets the sphere in (t_min, t_max): IntersectSphereFrom(...) >= 0, always the
// same answer, found sooner where it surely holds (shadow rays).
[[gnu::always_inline]] inline bool SphereBlocksRay(const glm::dvec3& f, const glm::dvec3& dir,
                                                   double radius, double t_min, double t_max) {
  return sphere_detail::SolveSphere<sphere_detail::Query::kAnyRoot>(f, dir, radius, t_min, t_max) >=
         0.0;
}

// The same for a ray given by its origin: smallest root t in (t_min, t_max) of
// |origin + t*dir - center| = radius, or a negative value.
inline double IntersectSphere(const glm::dvec3& origin, const glm::dvec3& dir,
                              const glm::dvec3& center, double radius, double t_min, double t_max) {
  return IntersectSphereFrom(origin - center, dir, radius, t_min, t_max);
}

}  // namespace tilecast
