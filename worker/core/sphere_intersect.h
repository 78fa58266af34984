// Ray/sphere intersection in double precision with the stable discriminant and roots of
// Ray Tracing Gems ch. 7 (Haines, Guenther, Akenine-Moeller); see shared/notes/numerics.md §2.
// Accurate from distance/radius 1 to well beyond 1e7, where float formulations (including
// Embree's native spheres) break down.
#pragma once

#include <cmath>
#include <glm/glm.hpp>
#include <limits>

namespace tilecast {

// Returns the smallest root t in (t_min, t_max) of |f + t*dir| = radius, where f is the ray's
// origin relative to the sphere's centre, or a negative value when there is none. `dir` need
// not be normalised; t is in units of |dir|. Taking f rather than the origin lets a caller
// that knows the origin relative to the centre more exactly than in render space (a ray
// leaving a sphere far from the camera) pass it without the cancellation of origin - center.
inline double IntersectSphereFrom(const glm::dvec3& f, const glm::dvec3& dir, double radius,
                                  double t_min, double t_max) {
  const double a = glm::dot(dir, dir);
  if (!(a > 0.0)) return -1.0;
  const double b = glm::dot(f, dir);  // Half of the textbook b.
  // Discriminant from the foot of the perpendicular from the centre onto the ray: the vector
  // f - (b/a) dir has error ~u*|f| rather than the ~u*|f|^2 of b*b - a*c.
  const glm::dvec3 perpendicular = f - (b / a) * dir;
  const double distance2 = glm::dot(perpendicular, perpendicular);
  // A clear miss needs no square root: with distance2 above radius^2 by far more than their
  // rounding, the discriminant below is negative anyway. (Embree calls a sphere's callback for
  // every ray that enters its bounding box, a fifth or more of which miss the sphere.) Not for
  // a radius whose square is subnormal or zero, where that margin does not hold.
  const double radius2 = radius * radius;
  if (radius2 >= std::numeric_limits<double>::min() && distance2 > radius2 * (1.0 + 1e-9)) {
    return -1.0;
  }
  const double distance = std::sqrt(distance2);  // glm::length, as before this early exit.
  const double discriminant = a * (radius - distance) * (radius + distance);
  if (discriminant < 0.0) return -1.0;
  const double c = glm::dot(f, f) - radius * radius;
  // Numerically stable roots: never subtract nearly equal numbers.
  const double q = -(b + std::copysign(std::sqrt(discriminant), b));
  double t0 = q / a;
  double t1 = q != 0.0 ? c / q : t0;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 > t_min && t0 < t_max) return t0;
  if (t1 > t_min && t1 < t_max) return t1;
  return -1.0;
}

// The same for a ray given by its origin: smallest root t in (t_min, t_max) of
// |origin + t*dir - center| = radius, or a negative value.
inline double IntersectSphere(const glm::dvec3& origin, const glm::dvec3& dir,
                              const glm::dvec3& center, double radius, double t_min, double t_max) {
  return IntersectSphereFrom(origin - center, dir, radius, t_min, t_max);
}

}  // namespace tilecast
