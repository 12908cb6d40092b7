#pragma once
/// @file A circle in the plane: a round column seen from above, an occluder.
#include "bevstruct/geometry/types.hpp"

namespace bevstruct {

/// A round column (or small structural element) seen from above.
template <class T>
struct Circle2 {
  Vec2<T> center_m = Vec2<T>::Zero();  ///< centre [m]
  T radius_m = T(0);                   ///< radius [m], ≥ 0
};

using Circle2d = Circle2<double>;
using Circle2f = Circle2<float>;

}  // namespace bevstruct
