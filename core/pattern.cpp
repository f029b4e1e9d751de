#include "pattern.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <yaml-cpp/yaml.h>

namespace calibd {

namespace {

bool parseInt(std::string_view s, int *out)
{
	auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
	return ec == std::errc() && ptr == s.data() + s.size();
}

bool parseDouble(const std::string &s, double *out)
{
	try {
		size_t used = 0;
		*out = std::stod(s, &used);
		return used == s.size() && std::isfinite(*out);
	} catch (const std::exception &) {
		return false;
	}
}

std::vector<std::string> splitFields(const std::string &s)
{
	std::vector<std::string> out;
	size_t start = 0;
	for (;;) {
		const size_t c = s.find(':', start);
		out.push_back(s.substr(start, c == std::string::npos ? std::string::npos : c - start));
		if (c == std::string::npos)
			return out;
		start = c + 1;
	}
}

// OpenCV's predefined dictionaries: name, cv::aruco::PREDEFINED_DICTIONARY_NAME
// value (core/charuco.cpp checks these against OpenCV) and marker count.
struct DictionaryInfo {
	const char *name;
	int id;
	int markers;
};

constexpr DictionaryInfo kDictionaries[] = {
	{ "DICT_4X4_50", 0, 50 },	    { "DICT_4X4_100", 1, 100 },	     { "DICT_4X4_250", 2, 250 },
	{ "DICT_4X4_1000", 3, 1000 },	    { "DICT_5X5_50", 4, 50 },	     { "DICT_5X5_100", 5, 100 },
	{ "DICT_5X5_250", 6, 250 },	    { "DICT_5X5_1000", 7, 1000 },    { "DICT_6X6_50", 8, 50 },
	{ "DICT_6X6_100", 9, 100 },	    { "DICT_6X6_250", 10, 250 },     { "DICT_6X6_1000", 11, 1000 },
	{ "DICT_7X7_50", 12, 50 },	    { "DICT_7X7_100", 13, 100 },     { "DICT_7X7_250", 14, 250 },
	{ "DICT_7X7_1000", 15, 1000 },	    { "DICT_ARUCO_ORIGINAL", 16, 1024 }, { "DICT_APRILTAG_16h5", 17, 30 },
	{ "DICT_APRILTAG_25h9", 18, 35 },   { "DICT_APRILTAG_36h10", 19, 2320 }, { "DICT_APRILTAG_36h11", 20, 587 },
};

const DictionaryInfo *findDictionary(const std::string &name)
{
	for (const DictionaryInfo &d : kDictionaries)
		if (name == d.name)
			return &d;
	return nullptr;
}

std::optional<PatternSpec> parseCharuco(const std::string &spec, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<PatternSpec> {
		if (error)
			*error = "pattern '" + spec + "': " + why +
				 " (expected charuco:COLSxROWS:SQUARE_METRES:MARKER_METRES:DICT[:legacy][:inverted]"
				 " with COLSxROWS the squares, e.g. charuco:8x11:0.02:0.015:DICT_5X5_100)";
		return std::nullopt;
	};

	const std::vector<std::string> f = splitFields(spec);
	if (f.size() < 5)
		return fail("needs size, square size, marker size and dictionary");
	const auto x = f[1].find('x');
	int squaresX = 0, squaresY = 0;
	if (x == std::string::npos || !parseInt(std::string_view(f[1]).substr(0, x), &squaresX) ||
	    !parseInt(std::string_view(f[1]).substr(x + 1), &squaresY))
		return fail("size must be COLSxROWS with integers (squares)");
	if (squaresX < 3 || squaresY < 3 || squaresX > 101 || squaresY > 101)
		return fail("squares must be between 3 and 101 in each direction");

	PatternSpec p;
	p.kind = PatternSpec::Kind::Charuco;
	p.cols = squaresX - 1;
	p.rows = squaresY - 1;
	if (!parseDouble(f[2], &p.squareSize) || !parseDouble(f[3], &p.markerSize))
		return fail("square and marker sizes must be numbers");
	if (p.squareSize <= 0.0 || p.squareSize > 10.0)
		return fail("square size must be in metres, > 0 and <= 10");
	if (p.markerSize <= 0.0 || p.markerSize >= p.squareSize)
		return fail("marker size must be > 0 and smaller than the square size");

	const DictionaryInfo *dict = findDictionary(f[4]);
	if (!dict)
		return fail("unknown dictionary '" + f[4] + "' (DICT_4X4_50 ... DICT_7X7_1000, DICT_ARUCO_ORIGINAL, "
			    "DICT_APRILTAG_16h5, _25h9, _36h10, _36h11)");
	p.dictionary = dict->name;
	p.dictionaryId = dict->id;
	for (size_t i = 5; i < f.size(); ++i) {
		if (f[i] == "legacy" && !p.legacy)
			p.legacy = true;
		else if (f[i] == "inverted" && !p.inverted)
			p.inverted = true;
		else
			return fail("unknown or repeated option '" + f[i] + "' (legacy, inverted)");
	}
	if (p.markerCount() > dict->markers)
		return fail("the board has " + std::to_string(p.markerCount()) + " markers but " + p.dictionary +
			    " only " + std::to_string(dict->markers));
	return p;
}

std::optional<PatternSpec> parseAprilgrid(const std::string &spec, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<PatternSpec> {
		if (error)
			*error = "pattern '" + spec + "': " + why +
				 " (expected aprilgrid:COLSxROWS:TAG_METRES:SPACING[:DICT] with COLSxROWS the tags and "
				 "SPACING the gap over the tag size, e.g. aprilgrid:6x6:0.088:0.3)";
		return std::nullopt;
	};
	const std::vector<std::string> f = splitFields(spec);
	if (f.size() < 4 || f.size() > 5)
		return fail("needs size, tag size, spacing and optionally a dictionary");
	const auto x = f[1].find('x');
	PatternSpec p;
	p.kind = PatternSpec::Kind::Aprilgrid;
	if (x == std::string::npos || !parseInt(std::string_view(f[1]).substr(0, x), &p.tagCols) ||
	    !parseInt(std::string_view(f[1]).substr(x + 1), &p.tagRows))
		return fail("size must be COLSxROWS with integers (tags)");
	if (p.tagCols < 2 || p.tagRows < 2 || p.tagCols > 50 || p.tagRows > 50)
		return fail("tags must be between 2 and 50 in each direction");
	if (!parseDouble(f[2], &p.tagSize) || !parseDouble(f[3], &p.tagSpacing))
		return fail("tag size and spacing must be numbers");
	if (p.tagSize <= 0.0 || p.tagSize > 10.0)
		return fail("tag size must be in metres, > 0 and <= 10");
	if (p.tagSpacing <= 0.0 || p.tagSpacing > 1.0)
		return fail("spacing must be > 0 and <= 1 (a fraction of the tag size)");
	const DictionaryInfo *dict = findDictionary(f.size() == 5 ? f[4] : "DICT_APRILTAG_36h11");
	if (!dict || std::string_view(dict->name).substr(0, 13) != "DICT_APRILTAG")
		return fail("unknown dictionary '" + f[4] + "' (DICT_APRILTAG_16h5, _25h9, _36h10, _36h11)");
	p.dictionary = dict->name;
	p.dictionaryId = dict->id;
	p.cols = 2 * p.tagCols;
	p.rows = 2 * p.tagRows;
	p.squareSize = 0.5 * p.tagSize * (1.0 + p.tagSpacing);
	if (p.markerCount() > dict->markers)
		return fail("the grid has " + std::to_string(p.markerCount()) + " tags but " + p.dictionary + " only " +
			    std::to_string(dict->markers));
	return p;
}

// A number as the spec string carries it: every digit, so the file and the
// string give the same pattern.
std::string exact(double v)
{
	char buf[40];
	snprintf(buf, sizeof(buf), "%.17g", v);
	return buf;
}

// Kalibr's target file as a spec string; empty with *why ("key 'K': what") when malformed.
std::string kalibrTargetSpec(const YAML::Node &root, std::string *why)
{
	auto number = [&](const char *key, double *out) {
		const YAML::Node n = root[key];
		if (!n) {
			*why = std::string("key '") + key + "': missing";
			return false;
		}
		if (!n.IsScalar() || !parseDouble(n.Scalar(), out)) {
			*why = std::string("key '") + key + "': not a number";
			return false;
		}
		return true;
	};
	auto integer = [&](const char *key, int *out) {
		double v = 0.0;
		if (!number(key, &v))
			return false;
		if (v != std::floor(v) || v < 1.0 || v > 1000.0) {
			*why = std::string("key '") + key + "': must be a whole number of at least 1";
			return false;
		}
		*out = static_cast<int>(v);
		return true;
	};
	if (!root.IsMap() || !root["target_type"] || !root["target_type"].IsScalar()) {
		*why = "key 'target_type': missing (aprilgrid or checkerboard)";
		return {};
	}
	const std::string type = root["target_type"].Scalar();
	int cols = 0, rows = 0;
	double a = 0.0, b = 0.0;
	if (type == "aprilgrid") {
		if (!integer("tagCols", &cols) || !integer("tagRows", &rows) || !number("tagSize", &a) ||
		    !number("tagSpacing", &b))
			return {};
		return "aprilgrid:" + std::to_string(cols) + "x" + std::to_string(rows) + ":" + exact(a) + ":" + exact(b);
	}
	if (type == "checkerboard") {
		if (!integer("targetCols", &cols) || !integer("targetRows", &rows) || !number("rowSpacingMeters", &a) ||
		    !number("colSpacingMeters", &b))
			return {};
		if (a != b) {
			*why = "key 'colSpacingMeters': " + exact(b) + " differs from rowSpacingMeters " + exact(a) +
			       " (calibd's chessboard squares are square)";
			return {};
		}
		return "chessboard:" + std::to_string(cols) + "x" + std::to_string(rows) + ":" + exact(a);
	}
	*why = "key 'target_type': unknown target type '" + type + "' (aprilgrid or checkerboard)";
	return {};
}

std::optional<PatternSpec> parseKalibrTarget(const std::string &path, std::string *error)
{
	auto fail = [&](const std::string &why) -> std::optional<PatternSpec> {
		if (error)
			*error = "target file '" + path + "': " + why;
		return std::nullopt;
	};
	std::ifstream in(path);
	if (!in)
		return fail("cannot be read");
	std::ostringstream text;
	text << in.rdbuf();
	YAML::Node root;
	try {
		root = YAML::Load(text.str());
	} catch (const YAML::Exception &e) {
		return fail("not YAML: " + std::string(e.what()));
	}
	std::string why;
	const std::string spec = kalibrTargetSpec(root, &why);
	if (spec.empty())
		return fail(why);
	auto p = PatternSpec::parse(spec, &why);
	if (!p)
		return fail(why);
	return p;
}

} // namespace

std::optional<PatternSpec> PatternSpec::parse(const std::string &spec, std::string *error)
{
	if (spec.rfind("charuco:", 0) == 0)
		return parseCharuco(spec, error);
	if (spec.rfind("aprilgrid:", 0) == 0)
		return parseAprilgrid(spec, error);
	if (spec.rfind("kalibr:", 0) == 0)
		return parseKalibrTarget(spec.substr(7), error);

	auto fail = [&](const std::string &why) -> std::optional<PatternSpec> {
		if (error)
			*error = "pattern '" + spec + "': " + why +
				 " (expected chessboard:COLSxROWS:SQUARE_METRES, e.g. chessboard:9x6:0.025)";
		return std::nullopt;
	};

	const auto c1 = spec.find(':');
	if (c1 == std::string::npos)
		return fail("missing ':'");
	if (spec.substr(0, c1) != "chessboard") {
		if (error)
			*error = "pattern '" + spec + "': unknown pattern kind '" + spec.substr(0, c1) +
				 "' (expected chessboard:COLSxROWS:SQUARE_METRES, "
				 "charuco:COLSxROWS:SQUARE_METRES:MARKER_METRES:DICT[:legacy][:inverted], "
				 "aprilgrid:COLSxROWS:TAG_METRES:SPACING[:DICT] or kalibr:TARGET.yaml)";
		return std::nullopt;
	}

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
	char buf[160];
	if (kind == Kind::Charuco) {
		snprintf(buf, sizeof(buf), "charuco:%dx%d:%g:%g:%s%s%s", squaresX(), squaresY(), squareSize, markerSize,
			 dictionary.c_str(), legacy ? ":legacy" : "", inverted ? ":inverted" : "");
		return buf;
	}
	if (kind == Kind::Aprilgrid) {
		snprintf(buf, sizeof(buf), "aprilgrid:%dx%d:%g:%g%s%s", tagCols, tagRows, tagSize, tagSpacing,
			 dictionary == "DICT_APRILTAG_36h11" ? "" : ":", dictionary == "DICT_APRILTAG_36h11" ? "" : dictionary.c_str());
		return buf;
	}
	snprintf(buf, sizeof(buf), "chessboard:%dx%d:%g", cols, rows, squareSize);
	return buf;
}

bool PatternSpec::squareHasMarker(int x, int y) const
{
	// OpenCV 4.6: the top-left square is black, markers where x + y is odd.
	// Older releases counted rows from the bottom, which moves the pattern
	// by one row when the number of rows is even.
	const bool shifted = legacy && squaresY() % 2 == 0;
	return ((x + y) % 2 == 1) != shifted;
}

int PatternSpec::markerCount() const
{
	if (kind == Kind::Aprilgrid)
		return tagCols * tagRows;
	int n = 0;
	for (int y = 0; y < squaresY(); ++y)
		for (int x = 0; x < squaresX(); ++x)
			n += squareHasMarker(x, y) ? 1 : 0;
	return n;
}

cv::Point3d PatternSpec::boardPoint(int k) const
{
	const int p = k % cols, q = k / cols;
	if (kind != Kind::Aprilgrid)
		return { squareSize * p, squareSize * q, 0.0 };
	// Kalibr's rows run up the print; the board's y runs down it from the top row.
	const double pitch = (1.0 + tagSpacing) * tagSize;
	const int top = rows - 1;
	return { (p / 2) * pitch + (p % 2) * tagSize, (top / 2 - q / 2) * pitch + (top % 2 - q % 2) * tagSize, 0.0 };
}

std::vector<cv::Point3d> PatternSpec::boardPoints() const
{
	std::vector<cv::Point3d> pts;
	pts.reserve(cornerCount());
	for (int k = 0; k < cornerCount(); ++k)
		pts.push_back(boardPoint(k));
	return pts;
}

std::vector<cv::Point3d> PatternSpec::boardPoints(const std::vector<int> &ids) const
{
	if (ids.empty())
		return boardPoints();
	std::vector<cv::Point3d> pts;
	pts.reserve(ids.size());
	for (int k : ids)
		if (k >= 0 && k < cornerCount())
			pts.push_back(boardPoint(k));
	return pts;
}

bool PatternSpec::validCornerIds(const std::vector<int> &ids, size_t corners, std::string *error) const
{
	auto fail = [error](std::string why) {
		if (error)
			*error = std::move(why);
		return false;
	};
	if (ids.empty()) {
		if (corners != static_cast<size_t>(cornerCount()))
			return fail(std::to_string(corners) + " corners without ids, the pattern has " +
				    std::to_string(cornerCount()));
		return true;
	}
	if (ids.size() != corners)
		return fail(std::to_string(corners) + " corners but " + std::to_string(ids.size()) + " ids");
	for (size_t i = 0; i < ids.size(); ++i) {
		if (ids[i] < 0 || ids[i] >= cornerCount())
			return fail("corner id " + std::to_string(ids[i]) + " is not on the board (0.." +
				    std::to_string(cornerCount() - 1) + ")");
		if (i > 0 && ids[i] <= ids[i - 1])
			return fail("corner ids are not ascending and distinct");
	}
	return true;
}

bool PatternSpec::cornersCollinear(const std::vector<int> &ids) const
{
	if (ids.empty())
		return cornerCount() < 3 || cols < 2 || rows < 2;
	if (ids.size() < 3 || cols <= 0)
		return true;
	if (kind == Kind::Aprilgrid) {
		// Grid indices are not proportional to positions: test the positions.
		const cv::Point3d a = boardPoint(ids[0]), b = boardPoint(ids.back());
		const double tol = 1e-9 * tagSize * tagSize * cols * rows;
		for (int k : ids) {
			const cv::Point3d c = boardPoint(k);
			if (std::abs((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)) > tol)
				return false;
		}
		return true;
	}
	// Exact: grid coordinates are integers.
	const long p0 = ids[0] % cols, q0 = ids[0] / cols;
	const long dp = ids.back() % cols - p0, dq = ids.back() / cols - q0;
	for (int k : ids)
		if (dp * (k / cols - q0) - dq * (k % cols - p0) != 0)
			return false;
	return true;
}

} // namespace calibd
