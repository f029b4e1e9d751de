#include "v4l2_device.h"

#include <fcntl.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "v4l2_options.h"

namespace calibd {

namespace {

std::string fixedString(const uint8_t *s, size_t n)
{
	size_t len = 0;
	while (len < n && s[len])
		++len;
	return std::string(reinterpret_cast<const char *>(s), len);
}

double intervalToFps(const v4l2_fract &f)
{
	return f.numerator ? double(f.denominator) / f.numerator : 0.0;
}

std::string readLine(const std::string &path)
{
	std::ifstream in(path);
	std::string line;
	std::getline(in, line);
	return line;
}

} // namespace

int V4l2Device::open(const std::string &path)
{
	close();
	path_ = path;
	struct stat st {};
	if (::stat(path.c_str(), &st) < 0)
		return -errno;
	if (!S_ISCHR(st.st_mode))
		return -ENOTTY;
	int fd;
	do {
		fd = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
	} while (fd < 0 && errno == EINTR);
	if (fd < 0)
		return -errno;
	fd_.reset(fd);
	return 0;
}

int V4l2Device::ioctl(unsigned long request, void *arg) const
{
	if (!fd_)
		return -EBADF;
	int r;
	do {
		r = ::ioctl(fd_.get(), request, arg);
	} while (r < 0 && errno == EINTR);
	return r < 0 ? -errno : 0;
}

int V4l2Device::queryCaps(V4l2Caps *caps) const
{
	v4l2_capability cap {};
	if (int r = ioctl(VIDIOC_QUERYCAP, &cap); r < 0)
		return r;
	caps->driver = fixedString(cap.driver, sizeof(cap.driver));
	caps->card = fixedString(cap.card, sizeof(cap.card));
	caps->busInfo = fixedString(cap.bus_info, sizeof(cap.bus_info));
	caps->deviceCaps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
	return 0;
}

int V4l2Device::enumFormats(std::vector<FormatDesc> *formats) const
{
	formats->clear();
	for (uint32_t i = 0; i < 256; ++i) {
		v4l2_fmtdesc fd {};
		fd.index = i;
		fd.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		int r = ioctl(VIDIOC_ENUM_FMT, &fd);
		if (r == -EINVAL)
			break;
		if (r < 0)
			return r;
		FormatDesc f;
		f.fourcc = fd.pixelformat;
		f.description = fixedString(fd.description, sizeof(fd.description));

		for (uint32_t j = 0; j < 1024; ++j) {
			v4l2_frmsizeenum fs {};
			fs.index = j;
			fs.pixel_format = fd.pixelformat;
			if (ioctl(VIDIOC_ENUM_FRAMESIZES, &fs) < 0)
				break;
			FrameSizeDesc s;
			if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
				s.minWidth = s.maxWidth = fs.discrete.width;
				s.minHeight = s.maxHeight = fs.discrete.height;
			} else {
				s.minWidth = fs.stepwise.min_width;
				s.maxWidth = fs.stepwise.max_width;
				s.stepWidth = fs.type == V4L2_FRMSIZE_TYPE_CONTINUOUS ? 1 : fs.stepwise.step_width;
				s.minHeight = fs.stepwise.min_height;
				s.maxHeight = fs.stepwise.max_height;
				s.stepHeight = fs.type == V4L2_FRMSIZE_TYPE_CONTINUOUS ? 1 : fs.stepwise.step_height;
			}
			if (s.isDiscrete()) {
				for (uint32_t k = 0; k < 64; ++k) {
					v4l2_frmivalenum fi {};
					fi.index = k;
					fi.pixel_format = fd.pixelformat;
					fi.width = s.maxWidth;
					fi.height = s.maxHeight;
					if (ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &fi) < 0)
						break;
					if (fi.type != V4L2_FRMIVAL_TYPE_DISCRETE)
						break; // a range: any rate within it, leave fps empty
					if (double fps = intervalToFps(fi.discrete); fps > 0)
						s.fps.push_back(fps);
				}
			}
			f.sizes.push_back(s);
			if (fs.type != V4L2_FRMSIZE_TYPE_DISCRETE)
				break;
		}
		formats->push_back(std::move(f));
	}
	return 0;
}

int V4l2Device::getFormat(v4l2_pix_format *pix) const
{
	v4l2_format fmt {};
	fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (int r = ioctl(VIDIOC_G_FMT, &fmt); r < 0)
		return r;
	*pix = fmt.fmt.pix;
	return 0;
}

int V4l2Device::setFormat(v4l2_pix_format *pix) const
{
	v4l2_format fmt {};
	fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	fmt.fmt.pix = *pix;
	if (int r = ioctl(VIDIOC_S_FMT, &fmt); r < 0)
		return r;
	*pix = fmt.fmt.pix;
	return 0;
}

int V4l2Device::setFrameRate(double fps, double *actualFps) const
{
	*actualFps = 0.0;
	v4l2_streamparm parm {};
	parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (int r = ioctl(VIDIOC_G_PARM, &parm); r < 0)
		return r;
	if (!(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME))
		return -ENOTSUP;
	// 1/fps as a fraction with 1000 as the denominator base keeps 29.97 exact enough.
	parm.parm.capture.timeperframe.numerator = 1000;
	parm.parm.capture.timeperframe.denominator = static_cast<uint32_t>(fps * 1000.0 + 0.5);
	if (int r = ioctl(VIDIOC_S_PARM, &parm); r < 0)
		return r;
	*actualFps = intervalToFps(parm.parm.capture.timeperframe);
	return 0;
}

int V4l2Device::getFrameRate(double *fps) const
{
	v4l2_streamparm parm {};
	parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (int r = ioctl(VIDIOC_G_PARM, &parm); r < 0)
		return r;
	*fps = intervalToFps(parm.parm.capture.timeperframe);
	return 0;
}

int V4l2Device::queryControls(std::vector<V4l2Control> *controls) const
{
	controls->clear();
	v4l2_queryctrl q {};
	q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
	for (int guard = 0; guard < 4096; ++guard) {
		int r = ioctl(VIDIOC_QUERYCTRL, &q);
		if (r < 0)
			break; // EINVAL: no more controls
		if (!(q.flags & V4L2_CTRL_FLAG_DISABLED) && q.type != V4L2_CTRL_TYPE_CTRL_CLASS) {
			V4l2Control c;
			c.id = q.id;
			c.name = normalizeControlName(fixedString(q.name, sizeof(q.name)));
			c.type = q.type;
			c.minimum = q.minimum;
			c.maximum = q.maximum;
			c.step = q.step;
			c.defaultValue = q.default_value;
			c.flags = q.flags;
			controls->push_back(c);
		}
		q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
	}
	return 0;
}

int V4l2Device::getControl(uint32_t id, int32_t *value) const
{
	v4l2_control c {};
	c.id = id;
	if (int r = ioctl(VIDIOC_G_CTRL, &c); r < 0)
		return r;
	*value = c.value;
	return 0;
}

int V4l2Device::setControl(uint32_t id, int32_t value) const
{
	v4l2_control c {};
	c.id = id;
	c.value = value;
	return ioctl(VIDIOC_S_CTRL, &c);
}

int V4l2Device::requestBuffers(uint32_t *count) const
{
	v4l2_requestbuffers req {};
	req.count = *count;
	req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	req.memory = V4L2_MEMORY_MMAP;
	if (int r = ioctl(VIDIOC_REQBUFS, &req); r < 0)
		return r;
	*count = req.count;
	return 0;
}

int V4l2Device::queryBuffer(uint32_t index, v4l2_buffer *buf) const
{
	*buf = {};
	buf->index = index;
	buf->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	buf->memory = V4L2_MEMORY_MMAP;
	return ioctl(VIDIOC_QUERYBUF, buf);
}

int V4l2Device::queueBuffer(uint32_t index) const
{
	v4l2_buffer buf {};
	buf.index = index;
	buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	buf.memory = V4L2_MEMORY_MMAP;
	return ioctl(VIDIOC_QBUF, &buf);
}

int V4l2Device::dequeueBuffer(v4l2_buffer *buf) const
{
	*buf = {};
	buf->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	buf->memory = V4L2_MEMORY_MMAP;
	return ioctl(VIDIOC_DQBUF, buf);
}

int V4l2Device::streamOn() const
{
	int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	return ioctl(VIDIOC_STREAMON, &type);
}

int V4l2Device::streamOff() const
{
	int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	return ioctl(VIDIOC_STREAMOFF, &type);
}

void V4l2Device::usbIdentity(const std::string &path, std::string *vendorProduct, std::string *serial)
{
	struct stat st {};
	if (::stat(path.c_str(), &st) < 0 || !S_ISCHR(st.st_mode))
		return;
	// /sys/dev/char/M:m/device is the interface; the USB device holding idVendor is above it.
	std::string dir = "/sys/dev/char/" + std::to_string(major(st.st_rdev)) + ":" +
			  std::to_string(minor(st.st_rdev)) + "/device";
	for (int up = 0; up < 3; ++up, dir += "/..") {
		const std::string vid = readLine(dir + "/idVendor");
		const std::string pid = readLine(dir + "/idProduct");
		if (!vid.empty() && !pid.empty()) {
			*vendorProduct = vid + ":" + pid;
			*serial = readLine(dir + "/serial");
			return;
		}
	}
}

} // namespace calibd
