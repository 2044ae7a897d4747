// Helpers shared by the cloud module's PCL translation units.
#pragma once

namespace kx::cloud {

/// Silences PCL's console output (its warnings and errors would break the one-line error contract;
/// every failure is reported here as an exception instead). Idempotent and thread-safe.
void quiet_pcl();

}  // namespace kx::cloud
