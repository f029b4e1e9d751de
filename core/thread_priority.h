#pragma once

// Which of calibd's threads waits when the CPUs are busy. A camera's capture
// thread does little (dequeue a buffer, hand the frame over, re-queue it) but
// must do it within a few frame periods, or the driver runs out of empty
// buffers and drops frames; detection and solves are long and can wait (the
// latest-frame slot keeps only the newest frame anyway). Measured in the
// emulated kernel guest, two 1280x720 30 fps cameras under a daemon detecting
// on every frame (its one CPU 100 % busy): the capture threads were at times
// late enough that the driver had no empty buffer left.
//
// lowerThisThreadPriority() raises the calling thread's nice value by
// kBackgroundNice (Linux: per thread; the threads it starts inherit it).
// Lowering a priority needs no privilege. Called first thing on the detection
// and solver threads; capture, control and web threads keep the process's.
namespace calibd {

inline constexpr int kBackgroundNice = 5; // CFS weight 335 against 1024

// 0, or -errno when the priority could not be changed (nothing else happens).
int lowerThisThreadPriority(int increment = kBackgroundNice);

} // namespace calibd
