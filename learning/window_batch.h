// A batch of windows of pressure frames, described as "distinct frames + which frame goes where".
//
// Window b of a batch holds w consecutive frames; h_t is the GRU state after its last frame, and
// pretraining predicts the `future` frames after it. Windows that start one frame apart share
// w - 1 frames. A batch keeps each distinct frame once (share_frames = true), so the encoder runs
// once per frame and the gradients of a frame used by several windows are summed - the same
// gradients as encoding every window on its own (share_frames = false, "the plain way"), at a
// fraction of the work.
#pragma once

#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "learning/tensor.h"

namespace learning {

template <typename T>
struct WindowBatch {
  Mat<T> frames;                  // (taps, distinct frames), raw pressures
  int window = 0;                 // w, frames per window
  int batch = 0;                  // B, windows
  int future = 0;                 // target frames per window (2 for pretraining)
  std::vector<int> input_frame;   // [t * B + b] -> column of `frames` (step t of window b)
  std::vector<int> target_frame;  // [k * B + b] -> column of `frames` (target k of window b)
};

// Windows of a (taps, T) series: window `starts[b]` covers frames s .. s+w-1, its targets are
// `horizon` frames apart after its last frame: s+w-1 + horizon * k for k = 1 .. future
// (horizon 1: the frames right after the window, s+w .. s+w+future-1).
template <typename T>
WindowBatch<T> make_window_batch(const Mat<T>& series, const std::vector<int>& starts, int window,
                                 int future = 0, bool share_frames = true, int horizon = 1) {
  if (window < 1) throw std::invalid_argument("make_window_batch: window must be >= 1");
  if (horizon < 1) throw std::invalid_argument("make_window_batch: horizon must be >= 1");
  const int span = window + horizon * future;  // frames from a window's first to its last target
  for (int s : starts)
    if (s < 0 || s + span > series.cols())
      throw std::out_of_range("make_window_batch: window starting at frame " + std::to_string(s) +
                              " needs " + std::to_string(span) + " frames, the series has " +
                              std::to_string(series.cols()));
  // offset[i]: frame i of a window (inputs, then targets) relative to the window's start
  std::vector<int> offset(static_cast<size_t>(window + future));
  for (int i = 0; i < window; ++i) offset[static_cast<size_t>(i)] = i;
  for (int k = 1; k <= future; ++k)
    offset[static_cast<size_t>(window + k - 1)] = window - 1 + horizon * k;
  const int used = window + future;  // frames a window uses

  WindowBatch<T> out;
  out.window = window;
  out.batch = static_cast<int>(starts.size());
  out.future = future;
  const int B = out.batch;
  out.input_frame.resize(static_cast<size_t>(window) * B);
  out.target_frame.resize(static_cast<size_t>(future) * B);
  if (B == 0) {
    out.frames.resize(series.rows(), 0);
    return out;
  }
  // column_of[series frame - first] -> column in out.frames
  std::vector<int> column_of;
  int first = 0;
  if (share_frames) {
    first = *std::min_element(starts.begin(), starts.end());
    const int last = *std::max_element(starts.begin(), starts.end()) + span;
    column_of.assign(static_cast<size_t>(last - first), -1);
    for (int s : starts)
      for (int o : offset) column_of[static_cast<size_t>(s + o - first)] = 0;
    int columns = 0;
    for (int& c : column_of)
      if (c == 0) c = columns++;
    out.frames.resize(series.rows(), columns);
    for (size_t i = 0; i < column_of.size(); ++i)
      if (column_of[i] >= 0) out.frames.col(column_of[i]) = series.col(first + static_cast<int>(i));
  } else {
    out.frames.resize(series.rows(), static_cast<Eigen::Index>(used) * B);
  }
  for (int b = 0; b < B; ++b)
    for (int i = 0; i < used; ++i) {
      const int frame = starts[static_cast<size_t>(b)] + offset[static_cast<size_t>(i)];
      int column;
      if (share_frames) {
        column = column_of[static_cast<size_t>(frame - first)];
      } else {
        column = i * B + b;  // time-major copies
        out.frames.col(column) = series.col(frame);
      }
      if (i < window)
        out.input_frame[static_cast<size_t>(i) * B + b] = column;
      else
        out.target_frame[static_cast<size_t>(i - window) * B + b] = column;
    }
  return out;
}

// B consecutive windows starting at `first_start` (the fastest batches: B + w + future - 1
// distinct frames for B * w inputs).
template <typename T>
WindowBatch<T> consecutive_windows(const Mat<T>& series, int first_start, int count, int window,
                                   int future = 0) {
  std::vector<int> starts(static_cast<size_t>(count));
  for (int b = 0; b < count; ++b) starts[static_cast<size_t>(b)] = first_start + b;
  return make_window_batch(series, starts, window, future, true);
}

// Windows given one by one as (taps, w) matrices (e.g. PPO states), no targets.
template <typename T>
WindowBatch<T> stack_windows(const std::vector<Mat<T>>& windows) {
  WindowBatch<T> out;
  if (windows.empty()) return out;
  const Eigen::Index taps = windows[0].rows();
  out.window = static_cast<int>(windows[0].cols());
  out.batch = static_cast<int>(windows.size());
  const int B = out.batch, w = out.window;
  out.frames.resize(taps, static_cast<Eigen::Index>(w) * B);
  out.input_frame.resize(static_cast<size_t>(w) * B);
  for (int b = 0; b < B; ++b) {
    const Mat<T>& win = windows[static_cast<size_t>(b)];
    if (win.rows() != taps || win.cols() != w)
      throw std::invalid_argument("stack_windows: window " + std::to_string(b) +
                                  " has a different shape");
    for (int t = 0; t < w; ++t) {
      out.frames.col(t * B + b) = win.col(t);
      out.input_frame[static_cast<size_t>(t) * B + b] = t * B + b;
    }
  }
  return out;
}

}  // namespace learning
