// placeholder
namespace pvm { void spec_placeholder() {} }
