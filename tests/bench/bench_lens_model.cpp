// Per-corner cost of the lens models: projection, projection with the
// Jacobians (point and intrinsics, through ceres::Jet), and unprojection,
// for opencv5, opencv8, fisheye, ds and eucm; the 5-coefficient CameraModel and
// the analytic ReprojectionCost (residuals + Jacobians of a 54-corner view)
// as the reference the solver uses today.
//
//   bench_lens_model [--benchmark_filter=...]

#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "camera_model.h"
#include "lens_model.h"
#include "reprojection_cost.h"

using namespace calibd;

namespace {

constexpr int kCorners = 54; // a 9x6 board

LensModel model(int kind)
{
	std::string error;
	switch (static_cast<LensKind>(kind)) {
	case LensKind::OpenCv5:
		return *LensModel::create(LensKind::OpenCv5, { 900, 0, 640, 0, 902, 360, 0, 0, 1 },
					  { -0.28, 0.09, 0.0007, -0.0004, -0.012 }, { 1280, 720 }, &error);
	case LensKind::OpenCv8:
		return *LensModel::create(LensKind::OpenCv8, { 610, 0, 643, 0, 612, 358, 0, 0, 1 },
					  { 2.1, 0.55, 0.0006, -0.0003, 0.012, 2.45, 1.1, 0.09 }, { 1280, 720 }, &error);
	case LensKind::DoubleSphere:
		return *LensModel::create(LensKind::DoubleSphere, { 245, 0, 401, 0, 245.5, 298, 0, 0, 1 }, { -0.2, 0.6 },
					  { 800, 600 }, &error);
	case LensKind::Eucm:
		return *LensModel::create(LensKind::Eucm, { 285, 0, 398, 0, 285.5, 301, 0, 0, 1 }, { 0.6, 1.1 }, { 800, 600 },
					  &error);
	case LensKind::Fisheye:
		break;
	}
	return *LensModel::create(LensKind::Fisheye, { 280, 0, 399.5, 0, 280.5, 299.5, 0, 0, 1 },
				  { 0.012, -0.002, 0.0002, -0.00001 }, { 800, 600 }, &error);
}

// Camera-frame points within 40 degrees of the axis, 0.5 to 2 m away.
std::vector<cv::Point3d> points()
{
	std::mt19937 rng(1);
	std::uniform_real_distribution<double> u(-0.8, 0.8), z(0.5, 2.0);
	std::vector<cv::Point3d> pts;
	for (int i = 0; i < kCorners; ++i) {
		const double d = z(rng);
		pts.push_back({ u(rng) * d, u(rng) * d * 0.6, d });
	}
	return pts;
}

void BM_Project(benchmark::State &state)
{
	const LensModel m = model(static_cast<int>(state.range(0)));
	const std::vector<cv::Point3d> pts = points();
	for (auto _ : state) {
		for (const cv::Point3d &p : pts) {
			cv::Point2d uv;
			benchmark::DoNotOptimize(m.project(p, &uv));
			benchmark::DoNotOptimize(uv);
		}
	}
	state.SetItemsProcessed(state.iterations() * kCorners);
	state.SetLabel(lensKindName(m.kind));
}
BENCHMARK(BM_Project)->DenseRange(0, 4);

void BM_ProjectJacobian(benchmark::State &state)
{
	const LensModel m = model(static_cast<int>(state.range(0)));
	const std::vector<cv::Point3d> pts = points();
	std::vector<double> dPoint(6), dParams(2 * m.parameterCount());
	for (auto _ : state) {
		for (const cv::Point3d &p : pts) {
			cv::Point2d uv;
			benchmark::DoNotOptimize(m.projectWithJacobian(p, &uv, dPoint.data(), dParams.data()));
			benchmark::DoNotOptimize(dParams.data());
		}
	}
	state.SetItemsProcessed(state.iterations() * kCorners);
	state.SetLabel(lensKindName(m.kind));
}
BENCHMARK(BM_ProjectJacobian)->DenseRange(0, 4);

void BM_Unproject(benchmark::State &state)
{
	const LensModel m = model(static_cast<int>(state.range(0)));
	const double rValid = m.validRadius();
	std::vector<cv::Point2d> pixels;
	for (const cv::Point3d &p : points()) {
		cv::Point2d uv;
		m.project(p, &uv);
		pixels.push_back(uv);
	}
	for (auto _ : state) {
		for (const cv::Point2d &uv : pixels) {
			cv::Vec3d ray;
			benchmark::DoNotOptimize(m.unproject(uv, &ray, rValid));
			benchmark::DoNotOptimize(ray);
		}
	}
	state.SetItemsProcessed(state.iterations() * kCorners);
	state.SetLabel(lensKindName(m.kind));
}
BENCHMARK(BM_Unproject)->DenseRange(0, 4);

void BM_ValidRadius(benchmark::State &state)
{
	const LensModel m = model(static_cast<int>(state.range(0)));
	for (auto _ : state)
		benchmark::DoNotOptimize(m.validRadius());
	state.SetLabel(lensKindName(m.kind));
}
BENCHMARK(BM_ValidRadius)->DenseRange(0, 4);

void BM_CameraModelProject(benchmark::State &state)
{
	const CameraModel cam = CameraModel::fromOpenCv({ 900, 0, 640, 0, 902, 360, 0, 0, 1 },
							{ -0.28, 0.09, 0.0007, -0.0004, -0.012 }, { 1280, 720 });
	const std::vector<cv::Point3d> pts = points();
	for (auto _ : state)
		for (const cv::Point3d &p : pts)
			benchmark::DoNotOptimize(cam.project(p));
	state.SetItemsProcessed(state.iterations() * kCorners);
}
BENCHMARK(BM_CameraModelProject);

// Residuals and both Jacobians of one view, per corner: what the solver pays today.
void BM_ReprojectionCostAnalytic(benchmark::State &state)
{
	const CameraModel cam = CameraModel::fromOpenCv({ 900, 0, 640, 0, 902, 360, 0, 0, 1 },
							{ -0.28, 0.09, 0.0007, -0.0004, -0.012 }, { 1280, 720 });
	std::vector<ReprojectionCorner> corners;
	for (int q = 0; q < 6; ++q)
		for (int p = 0; p < 9; ++p)
			corners.push_back({ 0.025 * p, 0.025 * q, 600.0, 300.0 });
	const ReprojectionCost cost(corners);
	const double pose[6] = { 0.2, -0.3, 0.1, -0.1, -0.06, 0.7 };
	const double *params[2] = { cam.params.data(), pose };
	std::vector<double> residuals(2 * kCorners), jIntr(2 * kCorners * CameraModel::kIntrinsicCount),
		jPose(2 * kCorners * 6);
	double *jacobians[2] = { jIntr.data(), jPose.data() };
	for (auto _ : state) {
		benchmark::DoNotOptimize(cost.Evaluate(params, residuals.data(), jacobians));
		benchmark::DoNotOptimize(jIntr.data());
	}
	state.SetItemsProcessed(state.iterations() * kCorners);
}
BENCHMARK(BM_ReprojectionCostAnalytic);

} // namespace

BENCHMARK_MAIN();
