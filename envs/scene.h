// A 2-D drawing of a task's current state in world units, for episode animations (`tailsafe
// render`, experiments/runner/render.h): the task adds shapes (Env::Draw), the renderer turns
// each frame into gnuplot objects. Colours are gnuplot's "#rrggbb".
#ifndef TAILSAFE_ENVS_SCENE_H_
#define TAILSAFE_ENVS_SCENE_H_

#include <string>
#include <vector>

namespace tailsafe::envs {

struct Scene {
  struct Shape {
    enum class Kind { kLine, kCircle, kRect };
    Kind kind = Kind::kLine;
    double x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // line ends; rect corners; circle centre (x0, y0)
    double radius = 0;                      // circle
    double width = 1;                       // line width in points (lines)
    bool filled = false;
    std::string colour = "#000000";
  };
  // The view in world units (the renderer keeps the aspect ratio).
  double x_lo = -1, x_hi = 1, y_lo = -1, y_hi = 1;
  std::vector<Shape> shapes;

  void Line(double x0, double y0, double x1, double y1, const std::string& colour, double width) {
    shapes.push_back({Shape::Kind::kLine, x0, y0, x1, y1, 0, width, false, colour});
  }
  void Circle(double x, double y, double r, const std::string& colour, bool filled) {
    shapes.push_back({Shape::Kind::kCircle, x, y, 0, 0, r, 1, filled, colour});
  }
  void Rect(double x0, double y0, double x1, double y1, const std::string& colour, bool filled) {
    shapes.push_back({Shape::Kind::kRect, x0, y0, x1, y1, 0, 1, filled, colour});
  }
  void View(double xl, double xh, double yl, double yh) {
    x_lo = xl, x_hi = xh, y_lo = yl, y_hi = yh;
  }
};

// The shared palette: the unsafe region (shaded), the agent, obstacles, the goal.
inline constexpr const char* kUnsafeColour = "#f4c7c3";
inline constexpr const char* kAgentColour = "#4477aa";
inline constexpr const char* kObstacleColour = "#cc3311";
inline constexpr const char* kGoalColour = "#228833";

}  // namespace tailsafe::envs

#endif  // TAILSAFE_ENVS_SCENE_H_
