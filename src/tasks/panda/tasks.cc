// The five long-horizon tasks, each made of the parts in its folder
// (<task>/scene.cc, planner.cc, cases.cc) and created on first use.
#include "buffer_exchange/buffer_exchange.h"
#include "covered_peg_assembly/covered_peg_assembly.h"
#include "drawer_exchange/drawer_exchange.h"
#include "long_horizon.h"
#include "pour_and_return/pour_and_return.h"
#include "retrieve_and_store/retrieve_and_store.h"

namespace appl::tasks::panda {

namespace {

// One instance of the task made of `parts`, created on first use.
template <TaskParts (*parts)()>
const LongHorizonTask& Assembled() {
  static const AssembledTask kTask(parts());
  return kTask;
}

}  // namespace

const LongHorizonTask& DrawerExchange() { return Assembled<drawer_exchange::Parts>(); }
const LongHorizonTask& BufferExchange() { return Assembled<buffer_exchange::Parts>(); }
const LongHorizonTask& RetrieveAndStore() { return Assembled<retrieve_and_store::Parts>(); }
const LongHorizonTask& CoveredPegAssembly() { return Assembled<covered_peg_assembly::Parts>(); }
const LongHorizonTask& PourAndReturn() { return Assembled<pour_and_return::Parts>(); }

}  // namespace appl::tasks::panda
