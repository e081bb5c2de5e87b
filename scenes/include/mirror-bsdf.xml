<!-- A single BSDF as the root object of a file, included inside a shape of instances.xml. -->
<bsdf type="conductor" version="3.0.0">
    <string name="material" value="none"/>
</bsdf>
