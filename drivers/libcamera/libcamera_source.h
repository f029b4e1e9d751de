#pragma once

#include <atomic>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "frame_source.h"

namespace libcamera {
class Camera;
class CameraConfiguration;
class CameraManager;
class FrameBufferAllocator;
class Request;
class Stream;
struct StreamConfiguration;
} // namespace libcamera

namespace calibd {

struct LibcameraOptions {
	std::string camera;  // camera id, or an index into the manager's list
	unsigned width = 0;  // 0: the role's default size
	unsigned height = 0;
	std::string format;  // "", "BGR888", "RGB888", "YUYV", "NV12", "R8"
	bool videoRole = false; // StreamRole::VideoRecording instead of Viewfinder
	unsigned stallMs = 3000;

	static std::optional<LibcameraOptions> parse(const std::string &rest, std::string *error);
};

// A libcamera camera. Completion work is moved off libcamera's thread: the
// requestCompleted handler only queues the request and wakes our own thread,
// which converts to grey, calls the FrameCallback and re-queues the request.
class LibcameraSource : public FrameSource {
public:
	static std::unique_ptr<FrameSource> create(const std::string &rest, std::string *error);

	explicit LibcameraSource(LibcameraOptions options);
	~LibcameraSource() override;

	int open() override;
	int start(FrameCallback onFrame, EventCallback onEvent) override;
	void stop() override;
	void close() override;

	SourceIdentity identity() const override;
	bool isVideo() const override { return true; }
	std::string describe() const override;
	std::map<std::string, std::string> provenance() const override;

	uint64_t framesDelivered() const { return frames_; }
	uint64_t errorFrames() const { return errorFrames_; }

	// Ids of the cameras libcamera sees (starts the shared manager if needed).
	static std::vector<std::string> listCameras(std::string *error);

private:
	struct Mapping {
		void *addr = nullptr;
		size_t length = 0;
	};
	struct PlaneView {
		const uint8_t *data = nullptr;
		size_t length = 0;
	};

	int fail(int err, const std::string &message);
	int mapBuffers();
	// The parts of open(): find the camera (camera_ set), choose, validate and
	// apply its stream configuration (config_ set), take its figures.
	int findCamera();
	int configureStream();
	void takeStreamFormat(const libcamera::StreamConfiguration &sc);
	void unmapBuffers();
	void requestComplete(libcamera::Request *request);
	void cameraRemoved(std::shared_ptr<libcamera::Camera> camera);
	void workLoop();
	void process(libcamera::Request *request);

	LibcameraOptions options_;
	std::shared_ptr<libcamera::CameraManager> manager_;
	std::shared_ptr<libcamera::Camera> camera_;
	bool acquired_ = false;
	std::unique_ptr<libcamera::CameraConfiguration> config_;
	libcamera::Stream *stream_ = nullptr;
	std::unique_ptr<libcamera::FrameBufferAllocator> allocator_;
	std::vector<std::unique_ptr<libcamera::Request>> requests_;
	std::vector<Mapping> mappings_;
	std::map<const void *, std::vector<PlaneView>> planes_; // FrameBuffer* -> mapped planes

	unsigned width_ = 0, height_ = 0, stride_ = 0;
	uint32_t fourcc_ = 0;
	std::string formatName_;
	PixelFormat frameFormat_ = PixelFormat::BGR888;
	cv::Mat grey_;
	Frame frame_;

	std::mutex mutex_;
	std::condition_variable wake_;
	std::vector<libcamera::Request *> completed_; // capacity reserved: no allocation per frame
	std::vector<libcamera::Request *> work_;
	bool quit_ = false;
	bool removed_ = false;
	std::atomic<bool> streaming_{ false };
	std::thread worker_;
	FrameCallback onFrame_;
	EventCallback onEvent_;
	std::atomic<uint64_t> frames_{ 0 }, errorFrames_{ 0 };
};

} // namespace calibd
