// placeholder, replaced by the network implementation
namespace pvm { void network_placeholder() {} }
