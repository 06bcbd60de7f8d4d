#pragma once
/// @file report.hpp
/// A campaign file as one self-contained HTML page (`tethersim report`): its
/// purpose (the campaign's TOML), outcome probabilities per arm with their
/// intervals, metric quantiles, the variants' and models' comparisons, the
/// sensitivities, the failed and lost samples with the `tethersim rerun`
/// command of each, and its provenance. Figures are inline SVG; the page
/// loads nothing else, and prints to PDF.
#include <string>

namespace tethersim {

/// The report of the campaign file at `path`; InputError when it is none.
/// `shown` is how the rerun commands name the file (default: `path`).
std::string campaign_report_html(const std::string& path, const std::string& shown = "");

}  // namespace tethersim
