#include "pattern.h"

#include <charconv>
#include <cmath>

namespace calibd {

namespace {

bool parseInt(std::string_view s, int *out)
{
	auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
	return ec == std::errc() && ptr == s.data() + s.size();
}

} // namespace

std::optional<PatternSpec> PatternSpec::parse(const std::string &spec, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<PatternSpec> {
		if (error)
			*error = "pattern '" + spec + "': " + why +
				 " (expected chessboard:COLSxROWS:SQUARE_METRES, e.g. chessboard:9x6:0.025)";
		return std::nullopt;
	};

	const auto c1 = spec.find(':');
	if (c1 == std::string::npos)
		return fail("missing ':'");
	if (spec.substr(0, c1) != "chessboard")
		return fail("unknown pattern kind '" + spec.substr(0, c1) + "'");

	const auto c2 = spec.find(':', c1 + 1);
	const std::string dims = spec.substr(c1 + 1, c2 == std::string::npos ? std::string::npos : c2 - c1 - 1);
	const auto x = dims.find('x');
	if (x == std::string::npos)
		return fail("size must be COLSxROWS");

	PatternSpec p;
	if (!parseInt(std::string_view(dims).substr(0, x), &p.cols) ||
	    !parseInt(std::string_view(dims).substr(x + 1), &p.rows))
		return fail("size must be COLSxROWS with integers");
	if (p.cols < 3 || p.rows < 3 || p.cols > 100 || p.rows > 100)
		return fail("inner corners must be between 3 and 100 in each direction");
	if (p.cols == p.rows)
		return fail("a square board (" + dims + ") is ambiguous under rotation; use one with COLS != ROWS");

	p.squareSize = 1.0;
	if (c2 != std::string::npos) {
		const std::string sq = spec.substr(c2 + 1);
		try {
			size_t used = 0;
			p.squareSize = std::stod(sq, &used);
			if (used != sq.size())
				return fail("square size '" + sq + "' is not a number");
		} catch (const std::exception &) {
			return fail("square size '" + sq + "' is not a number");
		}
		if (!std::isfinite(p.squareSize) || p.squareSize <= 0.0 || p.squareSize > 10.0)
			return fail("square size must be in metres, > 0 and <= 10");
	}
	return p;
}

std::string PatternSpec::toString() const
{
	char buf[96];
	snprintf(buf, sizeof(buf), "chessboard:%dx%d:%g", cols, rows, squareSize);
	return buf;
}

std::vector<cv::Point3d> PatternSpec::boardPoints() const
{
	std::vector<cv::Point3d> pts;
	pts.reserve(cornerCount());
	for (int q = 0; q < rows; ++q)
		for (int p = 0; p < cols; ++p)
			pts.emplace_back(squareSize * p, squareSize * q, 0.0);
	return pts;
}

} // namespace calibd
