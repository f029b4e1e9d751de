#include "calibration.h"

#include <cstdio>

namespace calibd {

std::string SolverSummary::brief() const
{
	if (!run)
		return "not run";
	char buf[160];
	snprintf(buf, sizeof(buf), "%s, %d iterations, cost %.6g -> %.6g, %.1f ms%s%s", usable ? "usable" : "unusable",
		 iterations, initialCost, finalCost, timeMs, warmStarted ? ", warm start" : "",
		 converged ? "" : ", not converged");
	std::string s = buf;
	if (!termination.empty())
		s += " (" + termination + ")";
	return s;
}

std::string ModelSuggestion::text() const
{
	const std::string name = lensKindName(kind);
	char buf[48];
	snprintf(buf, sizeof(buf), "%.2f px", rms);
	return "the " + name + " model fits these views at " + buf + ": --model " + name + " (model: " + name +
	       " in a config)";
}

} // namespace calibd
