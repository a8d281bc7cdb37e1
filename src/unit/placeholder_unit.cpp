// placeholder, replaced by the unit implementation
namespace pvm { void unit_placeholder() {} }
