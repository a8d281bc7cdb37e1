// placeholder
namespace pvm { void io_placeholder() {} }
