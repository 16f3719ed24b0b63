// Precompiled header of the policy module (LibTorch).
#pragma once

#include "appl/core/pch.h"

#include <torch/torch.h>
