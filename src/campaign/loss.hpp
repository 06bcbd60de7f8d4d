#pragma once
/// @file loss.hpp
/// Reading [campaign] loss (LossCriterion, campaign.hpp).
#include <string>

#include "io/strict_toml.hpp"
#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

/// [campaign] loss: strings (rupture, collision, attachment_lost,
/// slack_after_capture, tether_end, not_settled) and inline tables
/// ({ slack_longer_than = S }, { min_tension_below = N, after = S }), each
/// outcome at most once. InputError names `origin`, the key and the entry.
LossCriterion parse_loss_criterion(const toml::node& n, const std::string& origin);

}  // namespace tethersim
