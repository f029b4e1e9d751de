#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <linux/videodev2.h>

#include "unique_fd.h"
#include "v4l2_format.h"

namespace calibd {

// What QUERYCAP says about a node.
struct V4l2Caps {
	std::string driver;
	std::string card;
	std::string busInfo;
	uint32_t deviceCaps = 0; // device_caps where present, else capabilities

	bool canCapture() const { return deviceCaps & V4L2_CAP_VIDEO_CAPTURE; }
	bool canCaptureMplane() const { return deviceCaps & V4L2_CAP_VIDEO_CAPTURE_MPLANE; }
	bool canStream() const { return deviceCaps & V4L2_CAP_STREAMING; }
};

// One control as QUERYCTRL reports it.
struct V4l2Control {
	uint32_t id = 0;
	std::string name;       // normalized ("focus_absolute")
	uint32_t type = 0;
	int32_t minimum = 0, maximum = 0, step = 1, defaultValue = 0;
	uint32_t flags = 0;
};

// A V4L2 video node: the ioctls calibd uses, nothing more. Every call returns 0
// or -errno (EINTR is retried) and leaves the message to its caller.
class V4l2Device {
public:
	V4l2Device() = default;
	V4l2Device(const V4l2Device &) = delete;
	V4l2Device &operator=(const V4l2Device &) = delete;

	// Opens O_RDWR | O_NONBLOCK | O_CLOEXEC; refuses what is not a character device.
	int open(const std::string &path);
	void close() { fd_.reset(); }
	bool isOpen() const { return fd_.isValid(); }
	int fd() const { return fd_.get(); }
	const std::string &path() const { return path_; }

	int ioctl(unsigned long request, void *arg) const;

	int queryCaps(V4l2Caps *caps) const;
	// ENUM_FMT + ENUM_FRAMESIZES + ENUM_FRAMEINTERVALS for single-planar capture.
	int enumFormats(std::vector<FormatDesc> *formats) const;
	int getFormat(v4l2_pix_format *pix) const;
	int setFormat(v4l2_pix_format *pix) const;
	// Sets the frame interval to 1/fps; *actualFps gets what the device took (0 if it
	// cannot set rates).
	int setFrameRate(double fps, double *actualFps) const;
	int getFrameRate(double *fps) const;

	int queryControls(std::vector<V4l2Control> *controls) const;
	int getControl(uint32_t id, int32_t *value) const;
	int setControl(uint32_t id, int32_t value) const;

	int requestBuffers(uint32_t *count) const;
	int queryBuffer(uint32_t index, v4l2_buffer *buf) const;
	int queueBuffer(uint32_t index) const;
	int dequeueBuffer(v4l2_buffer *buf) const;
	int streamOn() const;
	int streamOff() const;

	// Sysfs facts for the node's identity: "vvvv:pppp" and serial where the device is USB.
	static void usbIdentity(const std::string &path, std::string *vendorProduct, std::string *serial);

private:
	UniqueFd fd_;
	std::string path_;
};

} // namespace calibd
