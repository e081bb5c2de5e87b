<!-- A scene as the mitsuba-blender exporter writes one (a Blender scene lit by a point, a spot and a sun light): version 2.1.0, Blender's Z-up world, matrices for every transform, the camera's principal point offsets from a lens shift (0.1, 0.05 at 320 x 180), Cycles' gaussian pixel filter (width 1.5), PLY meshes as Mitsuba's writer writes them, twosided diffuse materials with a JPEG and a PNG texture, a twosided glossy (conductor) and a glass (IOR 1.45), each standing 0.002 above the floor (faces coincident with the floor would make the nearest of two surfaces a matter of rounding). Two things differ from an exported file, for the exact validation: the integrator is whitted (an exported file names path, which the render command's whitted option replaces) and the sampler stratified without jitter (an exported file names independent; refray traces cell centres whatever the sampler). -->
<scene version="2.1.0">
	<default name="spp" value="4"/>
	<default name="width" value="320"/>
	<default name="height" value="180"/>
	<default name="max_depth" value="4"/>

	<integrator type="whitted">
		<integer name="max_depth" value="$max_depth"/>
	</integrator>
	<sensor type="perspective">
		<string name="fov_axis" value="x"/>
		<float name="fov" value="39.597755"/>
		<float name="principal_point_offset_x" value="0.100000"/>
		<float name="principal_point_offset_y" value="-0.088889"/>
		<float name="near_clip" value="0.100000"/>
		<float name="far_clip" value="100.000000"/>
		<transform name="to_world">
			<matrix value="-0.685353 -0.277109 -0.673425 7.358891 -0.728211 0.260800 0.633792 -6.925791 0.000000 0.924767 -0.380534 4.958309 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
		<sampler type="stratified">
			<integer name="sample_count" value="$spp"/>
			<boolean name="jitter" value="false"/>
		</sampler>
		<film type="hdrfilm">
			<integer name="width" value="$width"/>
			<integer name="height" value="$height"/>
			<rfilter type="gaussian">
				<float name="stddev" value="1.500000"/>
			</rfilter>
		</film>
	</sensor>

	<bsdf type="twosided" id="mat-Photo">
		<bsdf type="diffuse">
			<texture type="bitmap" name="reflectance">
				<string name="filename" value="textures/portrait-checker-420.jpg"/>
			</texture>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="mat-Floor">
		<bsdf type="diffuse">
			<texture type="bitmap" name="reflectance">
				<string name="filename" value="textures/tiles.png"/>
			</texture>
		</bsdf>
	</bsdf>
	<bsdf type="twosided" id="mat-Metal">
		<bsdf type="conductor">
			<rgb value="0.900000 0.700000 0.500000" name="specular_reflectance"/>
		</bsdf>
	</bsdf>
	<bsdf type="dielectric" id="mat-Glass">
		<float name="int_ior" value="1.450000"/>
		<rgb value="1.000000 1.000000 1.000000" name="specular_transmittance"/>
	</bsdf>

	<emitter type="point">
		<point name="position" x="4.076245" y="1.005454" z="5.903862"/>
		<rgb value="79.577469 79.577469 79.577469" name="intensity"/>
	</emitter>
	<emitter type="spot">
		<rgb value="159.154938 159.154938 159.154938" name="intensity"/>
		<float name="cutoff_angle" value="30.000000"/>
		<float name="beam_width" value="27.610137"/>
		<transform name="to_world">
			<matrix value="-0.800000 0.443964 0.403604 -3.000000 0.600000 0.591952 0.538138 -4.000000 0.000000 0.672673 -0.739940 6.000000 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
	</emitter>
	<emitter type="directional">
		<rgb value="1.500000 1.500000 1.500000" name="irradiance"/>
		<transform name="to_world">
			<matrix value="-0.857493 -0.415775 -0.303046 0.000000 -0.514496 0.692959 0.505076 0.000000 0.000000 0.589015 -0.808122 0.000000 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
	</emitter>

	<shape type="ply">
		<string name="filename" value="meshes/exported-plane.ply"/>
		<ref id="mat-Floor" name="bsdf"/>
	</shape>
	<shape type="ply">
		<string name="filename" value="meshes/exported-cube.ply"/>
		<transform name="to_world">
			<matrix value="0.939693 -0.342020 0.000000 0.000000 0.342020 0.939693 0.000000 0.000000 0.000000 0.000000 1.000000 1.002000 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
		<ref id="mat-Photo" name="bsdf"/>
	</shape>
	<shape type="ply">
		<string name="filename" value="meshes/exported-cube.ply"/>
		<boolean name="face_normals" value="true"/>
		<transform name="to_world">
			<matrix value="0.573406 0.401504 0.000000 -1.000000 -0.401504 0.573406 0.000000 -3.400000 0.000000 0.000000 0.700000 0.702000 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
		<ref id="mat-Metal" name="bsdf"/>
	</shape>
	<shape type="ply">
		<string name="filename" value="meshes/exported-cube.ply"/>
		<transform name="to_world">
			<matrix value="0.385673 -0.459627 0.000000 2.400000 0.459627 0.385673 0.000000 -1.400000 0.000000 0.000000 0.600000 0.602000 0.000000 0.000000 0.000000 1.000000"/>
		</transform>
		<ref id="mat-Glass" name="bsdf"/>
	</shape>
</scene>
