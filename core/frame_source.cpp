#include "frame_source.h"

namespace calibd {

namespace {

// Keeps [A-Za-z0-9._-], maps everything else to '_' and squeezes repeats.
std::string sanitize(const std::string &s)
{
	std::string out;
	out.reserve(s.size());
	for (unsigned char c : s) {
		const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
				c == '.' || c == '-';
		const char mapped = ok ? static_cast<char>(c) : '_';
		if (mapped == '_' && !out.empty() && out.back() == '_')
			continue;
		out.push_back(mapped);
	}
	while (!out.empty() && (out.back() == '_' || out.back() == '.'))
		out.pop_back();
	while (!out.empty() && (out.front() == '_' || out.front() == '.'))
		out.erase(out.begin());
	return out;
}

} // namespace

std::string SourceIdentity::key() const
{
	// Prefer what survives a replug and a move to another port: vendor:product +
	// serial; otherwise the bus position; the human name as a last resort.
	std::string k = sanitize(driver.substr(0, driver.find(':')));
	if (k.empty())
		k = "source";
	auto add = [&](const std::string &part) {
		const std::string s = sanitize(part);
		if (!s.empty())
			k += "_" + s;
	};
	if (!vendorProduct.empty() && !serial.empty()) {
		add(vendorProduct);
		add(serial);
	} else if (!busInfo.empty()) {
		add(vendorProduct);
		add(busInfo);
	} else {
		add(vendorProduct);
		add(card);
	}
	if (k.size() > 200)
		k.resize(200);
	return k;
}

bool SourceIdentity::sameCamera(const SourceIdentity &o) const
{
	const auto base = [](const std::string &d) { return d.substr(0, d.find(':')); };
	if (base(driver) != base(o.driver))
		return false;
	// A serial number identifies the unit wherever it is plugged.
	if (!serial.empty() && !o.serial.empty())
		return serial == o.serial && vendorProduct == o.vendorProduct;
	// Otherwise the same model on the same bus position.
	if (!vendorProduct.empty() && !o.vendorProduct.empty() && vendorProduct != o.vendorProduct)
		return false;
	if (!busInfo.empty() || !o.busInfo.empty())
		return busInfo == o.busInfo;
	return card == o.card;
}

} // namespace calibd
