// placeholder
namespace pvm { void topology_placeholder() {} }
